"""The planner node's backends: any planner of the registry (:mod:`core.planners`).

``nominal`` plans nothing: every cycle the node sends a nominal segment and the device's
low-level controller tracks its own nominal gait (the paper's first baseline). ``lip`` and
``ddpc`` are the planner hooks of :mod:`core.ddpc_hook` and :mod:`core.lip_hook` (state
sampling on the dt grid, the paper's references, the QPs of ``core``), built by
:func:`core.planners.build` as ``ddpc walk``/``ddpc eval`` build them in-process, so one
planner serves both paths. This module only adapts them to the node; it holds no control math.
"""

from __future__ import annotations

from typing import Any

from core import planners
from core.errors import ConfigError
from core.types import ExoState, PlanSegment


class HookPlanner:
    """A :class:`core.planners.Planner` (state -> segment or None) as a node backend.

    Args:
        hook: The planner (``core.planners.build``).
        model_id: Name of the G snapshot in use ("" for none).
    """

    def __init__(self, hook: Any, model_id: str = "") -> None:
        self.hook = hook
        self.source = hook.source
        self.model_id = model_id
        self._observe = getattr(hook, "observe", None)

    def observe(self, state: ExoState) -> None:
        """Every device state, in order (the node calls it for each state it received before
        each planning cycle): DDPC averages the CoP over each dt from these, as G's
        collection data does; in-process the walk's ``on_tick`` does the same."""
        if self._observe is not None:
            self._observe(state)

    def plan(self, state: ExoState) -> PlanSegment | None:
        """One planning cycle; None before the hook's first step or after a failed QP."""
        return self.hook(state)

    def close(self) -> None:
        """Waits for a background G rebuild still running."""
        close = getattr(self.hook, "close", None)
        if close is not None:
            close()


def _gait(profile: Any, step_length: float | None, duration: float):
    from sim.gait_library import nominal_gait
    from sim.model import build_model
    from sim.profile import UserProfile, load_profile

    prof = profile if isinstance(profile, UserProfile) else load_profile(profile or "default")
    if step_length is None:
        from sim.exoskeleton import ExoConfig

        step_length = ExoConfig().step_length  # the simulated device's default
    return nominal_gait(build_model(prof), step_length, duration).reference


def build_planner(
    controller: str,
    *,
    hyper: Any = None,
    model: Any = None,
    profile: Any = None,
    step_length: float | None = None,
    duration: float = 1.0,
    online: bool = False,
    model_id: str = "",
    gait: Any = None,
) -> HookPlanner:
    """A planner backend for ``controller`` (a name of :func:`core.planners.names`).

    Args:
        controller: The planner's registry name ("nominal", "lip", "ddpc", ...).
        hyper: ``core.hyper.Hyperparameters`` for DDPC (None: sized from ``model``).
        model: ``core.model.DataDrivenModel`` (DDPC without ``online``).
        profile: ``sim.profile.UserProfile`` or profile name of the nominal gait.
        step_length: Step length of the nominal gait [m].
        duration: Step duration of the nominal gait [s].
        online: DDPC learns G online (paper V-A: 5 s nominal, then T=250, rebuilt every 1.5 s).
        model_id: Name of the G snapshot (status display).
        gait: The nominal gait's ``core.reference.GaitReference`` if already made (None:
            made here from ``profile``, ``step_length`` and ``duration``).
    """
    kind = planners.kind(controller)
    if not kind.plans:
        return HookPlanner(kind.make(planners.PlannerSpec()))
    from core.ddpc_hook import OnlineSpec

    if kind.needs_model and model is None and not online:
        raise ConfigError(f"{controller} needs a data-driven model G: pass --model G_FILE or "
                          "--online")  # fmt: skip
    if gait is None:
        gait = _gait(profile, step_length, duration)
    spec = planners.PlannerSpec(gait=gait, hyper=hyper, model=None if online else model,
                                online=OnlineSpec() if online else None)  # fmt: skip
    mid = ("online" if online else model_id) if kind.needs_model else ""
    return HookPlanner(planners.build(controller, spec), mid)


def make_planner(
    controller: str,
    model: str | None = None,
    profile: str | None = None,
    step_length: float | None = None,
    online: bool = False,
) -> Any:
    """:func:`build_planner` from command-line values (``ddpc planner``)."""
    g = hyper = None
    if model is not None:
        from store.folder import DataStore

        snap = DataStore().load_snapshot(model)
        g = snap.model
        hyper = planners.hyper_for(g.t_ini, g.horizon, snap.spec.dt, max(g.samples, 1))
    return build_planner(
        controller,
        hyper=hyper,
        model=g,
        profile=profile,
        step_length=step_length,
        online=online,
        model_id=model or "",
    )
