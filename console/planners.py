"""Building the planner the console swaps in: nominal, LIP-MPC or DDPC for a profile.

The planners themselves live in ``core`` and their node adapters in ``bridge``; this module
only picks one, so the console never holds control math. A factory is
``(controller, hyper, model, profile, step_length) -> Planner`` (see :mod:`console.planner_switch`).
"""

from __future__ import annotations

from collections.abc import Callable

from console.planner_switch import Planner
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from sim.profile import UserProfile

PlannerFactory = Callable[
    [str, Hyperparameters, DataDrivenModel | None, UserProfile, float], Planner
]
"""(controller, hyperparameters, G or None, profile, step length [m]) -> planner."""


def default_factory(
    controller: str,
    hyper: Hyperparameters,
    model: DataDrivenModel | None,
    profile: UserProfile,
    step_length: float,
) -> Planner:
    """The project's planner adapters (``bridge.planner_adapter``)."""
    try:
        from bridge import planner_adapter
    except ModuleNotFoundError as exc:
        raise ConfigError(
            "bridge.planner_adapter is not available in this checkout: the console cannot "
            "build the nominal/LIP/DDPC planners; use `ddpc console --fake`"
        ) from exc
    if controller == "ddpc" and model is None:
        raise ConfigError("DDPC needs an accepted G: collect data and rebuild G first")
    return planner_adapter.build_planner(
        controller, hyper=hyper, model=model, profile=profile, step_length=step_length
    )
