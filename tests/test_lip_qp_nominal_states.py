"""LIP-MPC baseline: the QP (box-only CoP bounds, a slack on the stability row) is always
feasible; OSQP must solve it from states near the nominal gait (issue 4, the LIP baseline
fell from solver failures)."""

from __future__ import annotations

import numpy as np
import pytest

from core.lip_hook import LipHook
from core.lip_mpc import LIPMPC, LIPConfig
from core.polygon import SoleGeometry
from core.reference import GaitReference, ddpc_reference


def _gait() -> GaitReference:
    """A straight 0.15 m step: CoM from behind to ahead of the stance sole, swing foot forward."""
    t = np.linspace(0.0, 1.0, 8)
    com = np.vstack([-0.075 + 0.15 * t, -0.04 * np.sin(np.pi * t), np.full(8, 0.85)])
    swing = np.vstack([-0.15 + 0.30 * t, np.full(8, -0.2), 0.04 * np.sin(np.pi * t)])
    z = np.zeros((3, 8))
    return GaitReference(0.15, 0.2, 1.0, 0.85, com, swing, z, z)


@pytest.mark.parametrize("N", [300, 100])
def test_lip_qp_solves_from_states_near_the_reference(N):
    # Before the DCM form (issue 4), with free (c, v) states, 5 of these 20 failed at N = 300
    # ("primal infeasible" x4, "solved inaccurate"); N = 100 solved, in up to 500 iterations.
    cfg = LIPConfig(eps_abs=1e-4, eps_rel=1e-4, max_iter=1000, N=N)  # experiments' LIP_CONFIG
    gait = _gait()
    hook = LipHook(gait, cfg)
    mpc = LIPMPC(cfg)
    half = SoleGeometry().half_extent
    rng = np.random.default_rng(0)
    statuses = []
    for k in range(20):
        ref = ddpc_reference(gait, 0, 0.05 * k, cfg.dt, cfg.N)
        frame = hook.frame(0, ref.swing, ref.stance)
        c = ref.r_eta[0, 0:2] + rng.normal(scale=0.005, size=2)
        v = np.array([0.15, 0.0]) + rng.normal(scale=0.02, size=2)
        res = mpc.plan(np.array([c[0], c[1], v[0], v[1]]), frame, ref.r_eta, ref.r_mu, half)
        statuses.append(res.status)
    assert statuses.count("solved") == 20, statuses
