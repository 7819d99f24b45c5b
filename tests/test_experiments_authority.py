"""G's CoP authority on a closed-loop LIP: collinear data hides it, an exogenous target shows it.

The reference is the pendulum itself: a CoP held 1 cm further moves its CoM by
0.01 (1 - cosh(omega (N-1) dt)) at the horizon end (exact for the discretised LIP).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.lip_mpc import lip_matrices
from experiments.authority import authority_rows
from sim.collect import Samples
from store.fitting import FitSpec, fit_episodes

DT, Z = 0.02, 0.82
SPEC = FitSpec(T=800, t_ini=4, N=10, dt=DT)


def _closed_loop(seed: int, excitation: float, T: int = 700) -> Samples:
    """A LIP walked by a state feedback toward a target (the collection loop's structure).

    The CoP is a function of the CoM state and the target; the recorded CoP adds sensor noise
    (2 mm), which does not act on the pendulum; a small process noise moves the state. With
    ``excitation`` the target is a multisine of that RMS (m) per axis, else zero.
    """
    A, B = lip_matrices(Z, DT)
    w = math.sqrt(9.81 / Z)
    rng = np.random.default_rng(seed)
    t = np.arange(T) * DT
    f = 2 * math.pi * np.geomspace(0.2, 2.0, 12)
    ph = rng.uniform(0, 2 * math.pi, (2, 12))
    r = excitation * math.sqrt(2 / 12) * np.sin(f[None, :, None] * t + ph[:, :, None]).sum(1).T
    p_r = np.cumsum(rng.normal(scale=0.01, size=(T, 2)), axis=0)  # the right foot wanders
    x = np.zeros((2, 2))
    u, y = np.empty((T, 4)), np.empty((T, 6))
    for k in range(T):
        c = x[:, 0]
        y[k] = [c[0], c[1], Z, c[0] - p_r[k, 0], c[1] - p_r[k, 1], Z]
        p = c + 2.0 * (c - r[k]) + 1.5 * x[:, 1] / w
        pm = p + rng.normal(scale=0.002, size=2)
        u[k] = [*pm, *(pm - p_r[k])]
        for i in range(2):
            x[i] = A @ x[i] + B * p[i]
            x[i, 1] += rng.normal(scale=0.0005)
    return Samples(u=u, y=y, t=t, stance=np.zeros(T, int), dt=DT)


def test_rows_are_the_fits_authority_and_diagnostics():
    eps = [_closed_loop(s, 0.006) for s in (1, 2)]
    row, = authority_rows(eps, (1e-6,), SPEC)
    rep = fit_episodes(eps, FitSpec(T=800, t_ini=4, N=10, dt=DT, ridge=1e-6))
    assert row.ridge == 1e-6 and row.g_x == rep.authority.g_x and row.g_y == rep.authority.g_y
    assert row.lip == pytest.approx(0.01 * (1 - math.cosh(math.sqrt(9.81 / 0.82) * 9 * DT)))
    assert row.ratio_x == pytest.approx(row.g_x / row.lip)
    assert (row.input_rank, row.input_rows, row.phi_rows) == (56, 56, 4 * 4 + 6 * 4 + 4 * 10)
    assert row.holdout_rms_xy == rep.holdout.rms_xy and row.cond == rep.cond
    assert set(row.as_dict()) >= {"ratio_x", "ratio_y", "g_x", "cond"}


def test_no_excitation_hides_the_authority_an_exogenous_target_recovers_it():
    plain = authority_rows([_closed_loop(s, 0.0) for s in (1, 2)], (1e-8,), SPEC)[0]
    excited = authority_rows([_closed_loop(s, 0.006) for s in (1, 2)], (1e-8, 1e-4), SPEC)
    # Without excitation the input rows are full rank (the sensor noise) but the CoP varies
    # only with the state: least squares gets the CoP's effect wrong (here its sign).
    assert plain.input_rank == plain.input_rows
    assert plain.ratio_x < 0.5 and plain.ratio_y < 0.5
    # A 6 mm target excitation moves the CoP independently of the state: the LIP's gain.
    assert 0.8 < excited[0].ratio_x < 1.2 and 0.8 < excited[0].ratio_y < 1.2
    # A large ridge damps exactly those weakly excited directions again.
    assert excited[1].ratio_x < 0.5 and excited[1].ratio_y < 0.5
