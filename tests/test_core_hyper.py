"""Hyperparameters: paper defaults, the hardware set, validation messages."""

import numpy as np
import pytest

from core import HARDWARE_SET, PAPER_DEFAULTS, ConfigError, Hyperparameters


def test_paper_defaults_and_hardware_set():
    hp = PAPER_DEFAULTS
    assert (hp.T, hp.t_ini, hp.N, hp.dt) == (400, 10, 20, 0.02)
    assert hp.depth == 30 and hp.ticks_per_sample == 20
    hw = HARDWARE_SET
    assert (hw.T, hw.t_ini, hw.N, hw.dt) == (800, 20, 100, 0.015)
    assert hw.ticks_per_sample == 15
    assert hp.Q_matrix.shape == (6, 6) and hp.R_matrix.shape == (4, 4)
    np.testing.assert_array_equal(np.diag(hp.R_matrix), [1, 1, 1, 1])


def test_full_weight_matrices_and_hashability():
    Q = np.eye(6) * 3.0
    Q[0, 1] = Q[1, 0] = 0.5
    hp = Hyperparameters(Q=Q)
    np.testing.assert_array_equal(hp.Q_matrix, Q)
    assert hash(hp) == hash(Hyperparameters(Q=Q))
    assert hp.replace(N=21).N == 21


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"T": 200}, r"T=200 is too small for the Hankel depth L=T_ini\+N=30.*T >= 209"),
        ({"dt": 0.0155}, "not a multiple of the control period"),
        ({"planner_period": 0.0105}, "planner_period"),
        ({"N": 0}, "N must be a positive integer"),
        ({"Q": (1, 1, 1, 1, 1, -1)}, "Q must be positive definite"),
        ({"R": (1, 1, 1)}, r"R must be a \(4,\) diagonal"),
        ({"cop_margin": 0.08}, "cop_margin"),
        ({"com_lb": (1,) * 6, "com_ub": (0,) * 6}, "com_lb must be below"),
        ({"move_block": 30}, "move_block"),
        ({"ridge": -1.0}, "ridge"),
        ({"solver": "cvxpy"}, "solver must be 'osqp' or 'daqp'"),
    ],
)
def test_validation_names_the_field(changes, match):
    with pytest.raises(ConfigError, match=match):
        PAPER_DEFAULTS.replace(**changes)
