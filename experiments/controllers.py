"""The controller of a run: no planner (nominal), LIP-MPC, or DDPC with its G.

G for DDPC comes from a snapshot file (``g_file``), or is collected on the fly on the run's
own plant (the paper builds one G per randomized model), or is learned online.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from core.ddpc_hook import DdpcHook, OnlineSpec
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.lip_hook import LipHook
from core.lip_mpc import LIPConfig
from sim.exoskeleton import SimulatedExoskeleton
from sim.gait_library import nominal_gait
from sim.walk_session import Planner

LIP_CONFIG = LIPConfig(eps_abs=1e-4, eps_rel=1e-4, max_iter=1000)
"""LIP-MPC of the experiments: the paper's z, dt, N; OSQP tolerances 1e-4 (0.1 mm) instead of
the default 1e-5 and at most 1000 iterations (a solve past that counts as a failure), so a
run's solver time stays bounded (1e-5 gave 30-900 ms solves on this machine)."""


@dataclass
class Controller:
    """A run's planner hook (None for the nominal gait) and its statistics."""

    name: str
    """"nominal", "lip" or "ddpc" [-]."""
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


def hyper_for(t_ini: int, N: int, dt: float, T: int) -> Hyperparameters:
    """The planner's hyperparameters for a G of these sizes (weights: the defaults)."""
    return Hyperparameters(T=T, t_ini=t_ini, N=N, dt=dt)


def make_controller(spec, exo: SimulatedExoskeleton) -> Controller:
    """Builds the controller named by a :class:`experiments.runs.RunSpec`.

    Raises:
        ConfigError: Unknown controller.
        DataError: The G file is missing or malformed.
    """
    if spec.controller == "nominal":
        return Controller("nominal", None, {})
    gait = nominal_gait(exo.controller_model, exo.gait.step_length, exo.gait.duration).reference
    if spec.controller == "lip":
        return Controller("lip", LipHook(gait, LIP_CONFIG), {})
    if spec.controller != "ddpc":
        raise ConfigError(f"unknown controller {spec.controller!r}")
    if spec.online:
        on = OnlineSpec()
        return Controller("ddpc", DdpcHook(gait, hyper_for(10, 20, 0.02, on.T), None, on),
                          {"source": "online", "T": on.T, "rebuild_every": on.rebuild_every})
    model, info = _g_of(spec, exo)
    hp = hyper_for(model.t_ini, model.horizon, info["dt"], max(model.samples, 1))
    return Controller("ddpc", DdpcHook(gait, hp, model), info)


def _g_of(spec, exo: SimulatedExoskeleton):
    from experiments.fitting import FitSpec

    if spec.g_file:
        from ddpc.store import DataStore

        snap = DataStore().load_snapshot(spec.g_file)
        return snap.model, {"source": spec.g_file, "dt": snap.spec.dt,
                            "holdout_rms_xy": (snap.diagnostics.get("holdout") or {}).get(
                                "rms_xy")}
    from experiments.pipeline import collect_and_fit
    from experiments.runs import plant_options_of, plant_profile, randomization_of

    fit = FitSpec()
    rep = collect_and_fit(plant_profile(spec), fit, randomization=randomization_of(spec),
                          plant_options=plant_options_of(spec),
                          controller_model=exo.controller_model)
    h = rep.holdout
    return rep.model, {"source": "collected on the fly", "dt": fit.dt,
                       "holdout_rms_xy": None if h is None else h.rms_xy}
