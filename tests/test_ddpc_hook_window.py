"""The DDPC hook plans only from a past window inside the gait G was fitted on."""

from __future__ import annotations

import numpy as np

from core.hyper import Hyperparameters
from core.reference import GaitReference
from core.result import PlanResult
from core.types import LEFT, ExoState
from experiments.hooks import DdpcHook, OnlineSpec


class RecordingPlanner:
    """Stands in for the QP: records the past window of every step and plans the reference."""

    def __init__(self) -> None:
        self.windows: list[np.ndarray] = []

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift=1, stamp=0.0):
        self.windows.append(np.array(y_ini))
        return PlanResult("solved", True, r_mu, r_eta, 0.0, 1, 1e-4, 1e-4, 0.0, 0.0, 0.0,
                          0.02, "ddpc", stamp)


def _gait() -> GaitReference:
    z = np.zeros((3, 8))
    return GaitReference(0.15, 0.2, 1.0, 0.85, z, z, z, z)


def test_first_plan_waits_for_a_full_window_of_trained_steps():
    hp = Hyperparameters()  # T_ini 10, dt 0.02 s
    hook = DdpcHook(_gait(), hp, online=OnlineSpec(collect_until=1e9), active_from_step=1)
    hook.planner = RecordingPlanner()
    first_plan_t = None
    for k in range(200):  # 100 Hz calls; step 1 starts at t = 1.0 s
        t = 0.01 * k
        step = 0 if t < 1.0 - 1e-9 else 1
        s = ExoState(t=t, stance=LEFT, phase=(t % 1.0), step_index=step,
                     eta=np.full(6, float(step)), mu=np.zeros(4))
        hook.observe(s)
        if hook(s) is not None and first_plan_t is None:
            first_plan_t = t
    windows = hook.planner.windows
    assert windows, "the hook never planned"
    # Every window the QP saw holds only step-1 samples (marker 1), never the half step.
    assert all((w == 1.0).all() for w in windows)
    # Samples at t = 1.00, 1.02, ..., 1.18: the 10th is taken at 1.18 s.
    assert abs(first_plan_t - (1.0 + (hp.t_ini - 1) * hp.dt)) < 1e-9
    assert hook.active_samples == 50
