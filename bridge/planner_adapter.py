"""Planners for the planner node: nominal here, LIP-MPC and DDPC from ``core``.

``nominal`` plans nothing: every cycle the node sends a nominal segment and the device's
low-level controller tracks its own nominal gait (the paper's first baseline). ``lip`` and
``ddpc`` are the planners of ``core.planner_loop`` (state history, references, QP); this module
only builds them for a profile, step length, hyperparameters and data-driven model.
"""

from __future__ import annotations

from typing import Any

from core.errors import ConfigError
from core.types import ExoState, PlanSegment

CONTROLLERS = ("nominal", "lip", "ddpc")


class NominalPlanner:
    """No planning: the device tracks its nominal gait (node sends nominal segments)."""

    source = "nominal"
    model_id = ""

    def observe(self, state: ExoState) -> None:
        """Keeps nothing."""

    def plan(self, state: ExoState) -> PlanSegment | None:
        """Always None (see :meth:`bridge.planner_node.PlannerBackend.plan`)."""
        return None


def build_planner(
    controller: str,
    *,
    hyper: Any = None,
    model: Any = None,
    profile: Any = None,
    step_length: float | None = None,
) -> Any:
    """A planner backend for ``controller`` ("nominal", "lip" or "ddpc").

    Args:
        controller: Which planner.
        hyper: ``core.hyper.Hyperparameters`` (None: the paper's defaults).
        model: ``core.model.DataDrivenModel`` (required for ddpc).
        profile: ``sim.profile.UserProfile`` or profile name of the nominal gait.
        step_length: Step length of the nominal gait [m] (None: the simulator's default).
    """
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; use one of {CONTROLLERS}")
    if controller == "nominal":
        return NominalPlanner()
    if controller == "ddpc" and model is None:
        raise ConfigError("ddpc needs a data-driven model G: pass --model G_FILE ('ddpc fit')")
    try:
        from core import planner_loop
    except ModuleNotFoundError as exc:
        raise ConfigError(
            f"the {controller} planner needs core.planner_loop, which this checkout lacks"
        ) from exc
    return planner_loop.build(
        controller, hyper=hyper, model=model, profile=profile, step_length=step_length
    )


def make_planner(
    controller: str,
    model: str | None = None,
    profile: str | None = None,
    step_length: float | None = None,
) -> Any:
    """:func:`build_planner` from command-line values (``ddpc planner``)."""
    g = None
    if model is not None:
        from core.model import DataDrivenModel

        g = DataDrivenModel.load(model) if hasattr(DataDrivenModel, "load") else None
        if g is None:
            raise ConfigError(f"cannot load model {model}: no loader in core.model")
    return build_planner(controller, model=g, profile=profile, step_length=step_length)
