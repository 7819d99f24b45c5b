"""Support-polygon CoP bounds in both foot frames."""

import numpy as np
import pytest

from core import LEFT, RIGHT, DataError, SoleGeometry, cop_bounds, horizon_cop_bounds
from core.errors import ConfigError
from core.polygon import sole_halfspaces


def test_left_stance_box_in_both_frames():
    sole = SoleGeometry(0.30, 0.14, 0.02)  # half extent (0.13, 0.05)
    b = cop_bounds(LEFT, [0.1, 0.1, 0.0], [0.0, -0.1, 0.0], sole)
    np.testing.assert_allclose(b.lb, [-0.13, -0.05, 0.1 - 0.13, 0.2 - 0.05])
    np.testing.assert_allclose(b.ub, [0.13, 0.05, 0.1 + 0.13, 0.2 + 0.05])


def test_right_stance_box_in_both_frames():
    sole = SoleGeometry(0.30, 0.14, 0.0)
    b = cop_bounds(RIGHT, [0.0, 0.1], [0.2, -0.1], sole)
    np.testing.assert_allclose(b.lb, [0.2 - 0.15, -0.2 - 0.07, -0.15, -0.07])
    np.testing.assert_allclose(b.ub, [0.2 + 0.15, -0.2 + 0.07, 0.15, 0.07])


def test_horizon_bounds_follow_the_stance_schedule():
    sole = SoleGeometry()
    st = np.array([LEFT, LEFT, RIGHT])
    fl = np.array([[0.0, 0.1], [0.0, 0.1], [0.0, 0.1]])
    fr = np.array([[0.0, -0.1], [0.1, -0.1], [0.15, -0.1]])
    b = horizon_cop_bounds(st, fl, fr, sole)
    for k in range(3):
        one = cop_bounds(int(st[k]), fl[k], fr[k], sole)
        np.testing.assert_allclose(b.lb[k], one.lb)
        np.testing.assert_allclose(b.ub[k], one.ub)


def test_halfspaces_of_a_yawed_sole():
    sole = SoleGeometry(0.30, 0.14, 0.0)
    A, b = sole_halfspaces(np.pi / 2, sole)
    # rotated 90 deg: the long axis is along world y
    assert np.all(A @ np.array([0.0, 0.149]) <= b + 1e-12)
    assert np.any(A @ np.array([0.149, 0.0]) > b)


def test_bad_geometry_and_stance():
    with pytest.raises(ConfigError, match="margin"):
        SoleGeometry(0.3, 0.14, 0.08)
    with pytest.raises(DataError, match="stance"):
        cop_bounds(2, [0, 0], [0, 0], SoleGeometry())
