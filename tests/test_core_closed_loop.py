"""DDPC from data alone stabilises the (unstable) LIP in closed loop; open loop falls.

The model G is fitted on a noisy record of a LIP walking in place (core.synthetic); the plant is
the exact LIP, fed the first planned CoP every dt. The reference is the closed-form periodic
LIP gait with the same footholds, so the plant can follow it exactly.
"""

import numpy as np

from core import PAPER_DEFAULTS, DataDrivenModel, DDPCPlanner
from core.lip_mpc import lip_matrices
from core.synthetic import PeriodicLipGait, lip_walk_data

HP = PAPER_DEFAULTS
FEET = np.array([[0.0, 0.1], [0.0, -0.1]])


def _reference(gait, k0, n):
    """(r_eta (n, 6), r_mu (n, 4), stance foot (n, 2)) at samples k0..k0+n-1."""
    t = (k0 + np.arange(n)) * HP.dt
    com, _, foot = gait.evaluate(t)
    r_eta = np.c_[com - FEET[0], np.full(n, 0.8), com - FEET[1], np.full(n, 0.8)]
    r_mu = np.c_[foot - FEET[0], foot - FEET[1]]
    return r_eta, r_mu, foot


def _run(planner, steps=300, perturb=0.01):
    gait = PeriodicLipGait(length=0.0, width=0.2, duration=0.5)
    A, B = lip_matrices(0.8, HP.dt)
    k0 = 50
    r_eta, r_mu, _ = _reference(gait, k0 - HP.t_ini, HP.t_ini)
    u_hist, y_hist = list(r_mu), list(r_eta)  # the past window: on the gait
    com, vel, _ = gait.evaluate(np.array([k0 * HP.dt]))
    x = np.stack([com[0] + [perturb, perturb], vel[0]], axis=1)  # per axis [c, v]
    h = np.array(HP.cop_half_extent)
    errors, cop_ok = [], True
    for k in range(k0, k0 + steps):
        r_eta, r_mu, foot = _reference(gait, k, HP.N)
        c = x[:, 0]
        eta_k = np.r_[c - FEET[0], 0.8, c - FEET[1], 0.8]
        errors.append(np.abs(c - (r_eta[0, :2] + FEET[0])).max())
        if planner is None:
            p = foot[0]  # nominal: CoP on the stance sole centre, no feedback
        else:
            res = planner.step(
                np.array(u_hist[-HP.t_ini :]),
                np.array(y_hist[-HP.t_ini :]),
                r_eta,
                r_mu,
                r_mu - np.tile(h, 2),
                r_mu + np.tile(h, 2),
            ).raise_for_status()
            p = res.mu[0, :2] + FEET[0]
            cop_ok &= bool(np.all(np.abs(p - foot[0]) <= h + 1e-4))
        u_hist.append(np.r_[p - FEET[0], p - FEET[1]])
        y_hist.append(eta_k)
        for a in range(2):
            x[a] = A @ x[a] + B * p[a]
    return np.array(errors), cop_ok


def test_ddpc_from_data_tracks_the_gait_and_open_loop_falls():
    mu, eta = lip_walk_data(HP.T, HP.dt, seed=0)
    model = DataDrivenModel.fit(mu, eta, HP.t_ini, HP.N, ridge=1e-8)  # exact LTI data
    err, cop_ok = _run(DDPCPlanner(model, HP))
    assert cop_ok  # every applied CoP inside the stance sole (with margin)
    assert err[-100:].max() < 1e-3  # the 1 cm offset is absorbed: under 1 mm from 4 s on
    assert err[-100:].max() < 0.5 * err[:10].max()
    open_loop, _ = _run(None)
    assert open_loop[-1] > 1.0  # the pendulum diverges without feedback
