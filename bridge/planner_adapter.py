"""Planners for the planner node: nominal, LIP-MPC and DDPC.

``nominal`` plans nothing: every cycle the node sends a nominal segment and the device's
low-level controller tracks its own nominal gait (the paper's first baseline). ``lip`` and
``ddpc`` wrap the planner hooks of :mod:`core.ddpc_hook` and :mod:`core.lip_hook` (state
sampling on the dt grid, the paper's references, the QPs of ``core``), the same objects
``ddpc walk``/``ddpc eval`` run in-process, so one planner serves both paths. This module
only builds them; it holds no control math.
"""

from __future__ import annotations

from typing import Any

from core.errors import ConfigError
from core.types import ExoState, PlanSegment

CONTROLLERS = ("nominal", "lip", "ddpc")


class NominalPlanner:
    """No planning: the device tracks its nominal gait (the node sends nominal segments)."""

    source = "nominal"
    model_id = ""

    def observe(self, state: ExoState) -> None:
        """Keeps nothing."""

    def plan(self, state: ExoState) -> PlanSegment | None:
        """Always None (see :meth:`bridge.planner_node.PlannerBackend.plan`)."""
        return None

    def close(self) -> None:
        """Nothing to release."""


class HookPlanner:
    """A ``walk_session`` planner hook (state -> segment or None) as a node backend.

    Args:
        hook: ``core.ddpc_hook.DdpcHook`` or ``LipHook``.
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
) -> Any:
    """A planner backend for ``controller``.

    Args:
        controller: "nominal", "lip" or "ddpc".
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
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; use one of {CONTROLLERS}")
    if controller == "nominal":
        return NominalPlanner()
    from core.ddpc_hook import DdpcHook, OnlineSpec
    from core.lip_hook import LipHook
    from experiments.controllers import LIP_CONFIG, hyper_for

    if gait is None:
        gait = _gait(profile, step_length, duration)
    if controller == "lip":
        return HookPlanner(LipHook(gait, LIP_CONFIG))
    if online:
        on = OnlineSpec()
        hp = hyper or hyper_for(10, 20, 0.02, on.T)
        return HookPlanner(DdpcHook(gait, hp, None, on), "online")
    if model is None:
        raise ConfigError("ddpc needs a data-driven model G: pass --model G_FILE or --online")
    hp = hyper or hyper_for(model.t_ini, model.horizon, 0.02, max(model.samples, 1))
    return HookPlanner(DdpcHook(gait, hp, model), model_id)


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
        from ddpc.store import DataStore
        from experiments.controllers import hyper_for

        snap = DataStore().load_snapshot(model)
        g = snap.model
        hyper = hyper_for(g.t_ini, g.horizon, snap.spec.dt, max(g.samples, 1))
    return build_planner(
        controller,
        hyper=hyper,
        model=g,
        profile=profile,
        step_length=step_length,
        online=online,
        model_id=model or "",
    )
