"""The controller of a run: no planner (nominal), LIP-MPC, or DDPC with its G.

G for DDPC comes from a snapshot file (``g_file``), or is collected on the fly on the run's
own plant (the paper builds one G per randomized model), or is learned online.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from core import planners
from core.ddpc_hook import OnlineSpec
from core.planners import LIP_CONFIG, PlannerSpec, hyper_for
from sim.exoskeleton import SimulatedExoskeleton
from sim.gait_library import nominal_gait
from sim.walk_session import Planner

__all__ = ["LIP_CONFIG", "Controller", "hyper_for", "make_controller"]


@dataclass
class Controller:
    """A run's planner hook (None for the nominal gait) and its statistics."""

    name: str
    """The planner's registry name (:func:`core.planners.names`) [-]."""
    planner: Planner | None
    """The hook handed to walk_session [-]."""
    g_info: dict[str, Any]
    """Where G came from and its fit diagnostics (DDPC only) [-]."""

    def stats(self) -> dict:
        """QP statistics for the run's JSON (None for the nominal gait)."""
        hook = self.planner
        if hook is None:
            return {"qp_solve_ms_median": None, "qp_solve_ms_p99": None, "qp_failures": 0}
        hook.close()
        return {**hook.stats.as_dict(), **({"g": self.g_info} if self.g_info else {})}


def make_controller(spec, exo: SimulatedExoskeleton) -> Controller:
    """Builds the controller named by a :class:`experiments.runs.RunSpec`.

    Raises:
        ConfigError: Unknown controller.
        DataError: The G file is missing or malformed.
    """
    name = spec.controller
    kind = planners.kind(name)
    if not kind.plans:
        return Controller(name, None, {})
    gait = nominal_gait(exo.controller_model, exo.gait.step_length, exo.gait.duration).reference
    if not kind.needs_model:
        return Controller(name, planners.build(name, PlannerSpec(gait=gait)), {})
    if spec.online:
        on = OnlineSpec()
        return Controller(name, planners.build(name, PlannerSpec(gait=gait, online=on)),
                          {"source": "online", "T": on.T, "rebuild_every": on.rebuild_every})
    model, info = _g_of(spec, exo)
    hp = hyper_for(model.t_ini, model.horizon, info["dt"], max(model.samples, 1))
    return Controller(name, planners.build(name, PlannerSpec(gait=gait, hyper=hp, model=model)),
                      info)


def _g_of(spec, exo: SimulatedExoskeleton):
    from store.fitting import FitSpec

    if spec.g_file:
        from store.folder import DataStore

        snap = DataStore().load_snapshot(spec.g_file)
        return snap.model, {"source": spec.g_file, "dt": snap.spec.dt,
                            "holdout_rms_xy": (snap.diagnostics.get("holdout") or {}).get(
                                "rms_xy")}
    from experiments.runs import plant_options_of, plant_profile, randomization_of
    from store.pipeline import collect_and_fit

    fit = FitSpec()
    rep = collect_and_fit(plant_profile(spec), fit, randomization=randomization_of(spec),
                          plant_options=plant_options_of(spec),
                          controller_model=exo.controller_model)
    h = rep.holdout
    return rep.model, {"source": "collected on the fly", "dt": fit.dt,
                       "holdout_rms_xy": None if h is None else h.rms_xy}
