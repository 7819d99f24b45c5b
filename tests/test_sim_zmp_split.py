"""The double-support split at the ZMP (sim.passivity.split_at_zmp) against wrenches built
by hand: a contact force applied at a known ZMP, the feet side by side or turned."""

import numpy as np
import pinocchio as pin
import pytest

from sim.passivity import split_at_zmp

W = 900.0
"""Body weight of the cases [N]."""


def _base_jacobian(sole: pin.SE3, base: pin.SE3) -> np.ndarray:
    """(6, 6) base columns of a sole's LOCAL Jacobian, joints fixed: the sole's spatial
    velocity from the base's (both in their own frames)."""
    return (sole.inverse() * base).toActionMatrix()


def _case(yaw: float, p: np.ndarray, force: np.ndarray):
    base = pin.SE3(pin.rpy.rpyToMatrix(0.02, -0.03, yaw), np.array([0.01, 0.0, 0.9]))
    R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    left = pin.SE3(R, R @ np.array([0.0, 0.1, 0.0]))
    right = pin.SE3(R, R @ np.array([0.03, -0.1, 0.0]))
    J = [_base_jacobian(s, base) for s in (left, right)]
    # The base wrench of ``force`` applied at ``p``: the LEFT sole's wrench of it, mapped.
    f_l = np.r_[left.rotation.T @ force, left.rotation.T @ np.cross(p - left.translation, force)]
    F_b = J[0].T @ f_l
    return J, (left, right), F_b


def _cop(sole: pin.SE3, f: np.ndarray) -> np.ndarray:
    """World point on the ground (z = 0) where a sole's wrench has no horizontal moment."""
    F, m = sole.rotation @ f[:3], sole.rotation @ f[3:]
    M = np.cross(sole.translation, F) + m
    return np.array([-M[1] / F[2], M[0] / F[2]])


@pytest.mark.parametrize("yaw", [0.0, 0.3])
@pytest.mark.parametrize("frac", [0.25, 0.5, 0.8])
def test_each_sole_carries_its_share_with_its_cop_at_its_own_centre_across(yaw, frac):
    R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    c_l, c_r = R @ np.array([0.0, 0.1, 0.0]), R @ np.array([0.03, -0.1, 0.0])
    d = (c_r - c_l)[:2] / np.linalg.norm((c_r - c_l)[:2])
    behind = -0.06 * np.array([-d[1], d[0], 0.0])  # behind the soles' line, as a user's CoM
    p = c_l + frac * (c_r - c_l) + behind
    force = R @ np.array([12.0, -7.0, W])
    J, soles, F_b = _case(yaw, p, force)
    f = split_at_zmp(J[0], J[1], soles, F_b, 1.0)
    # The body gets the same wrench.
    np.testing.assert_allclose(J[0].T @ f[0] + J[1].T @ f[1], F_b, atol=1e-9)
    # Forces shared by where the ZMP is between the soles.
    for sole, fi, a in zip(soles, f, (1.0 - frac, frac), strict=True):
        np.testing.assert_allclose(sole.rotation @ fi[:3], a * force, atol=1e-9)
    # Each CoP on the line through the ZMP across the feet, at the sole's own centre.
    for sole, fi in zip(soles, f, strict=True):
        cop = _cop(sole, fi)
        assert abs((cop - sole.translation[:2]) @ d) < 1e-9  # no lateral offset
        u = np.array([-d[1], d[0]])
        assert abs((cop - p[:2]) @ u) < 1e-9  # as far along the feet as the ZMP


def test_a_zmp_beyond_a_sole_centre_puts_everything_on_that_sole():
    p = np.array([-0.02, 0.13, 0.0])  # outside the left sole centre
    force = np.array([0.0, 0.0, W])
    J, soles, F_b = _case(0.0, p, force)
    f = split_at_zmp(J[0], J[1], soles, F_b, 1.0)
    np.testing.assert_allclose(f[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(J[0].T @ f[0], F_b, atol=1e-9)
    np.testing.assert_allclose(_cop(soles[0], f[0]), p[:2], atol=1e-9)


def test_the_static_ratio_would_put_both_cops_at_the_zmp_between_the_feet():
    """What the split replaces: each sole its share of the whole wrench (the old law)."""
    p = np.array([-0.06, 0.05, 0.0])
    J, soles, F_b = _case(0.0, p, np.array([0.0, 0.0, W]))
    for Jb, sole in zip(J, soles, strict=True):
        ratio = 0.5 * np.linalg.solve(Jb.T, F_b)
        np.testing.assert_allclose(_cop(sole, ratio), p[:2], atol=1e-9)  # 5 cm off its centre
    f = split_at_zmp(J[0], J[1], soles, F_b, 1.0)
    d = soles[1].translation[:2] - soles[0].translation[:2]
    for sole, fi in zip(soles, f, strict=True):  # at their own centres across the feet
        assert abs((_cop(sole, fi) - sole.translation[:2]) @ d) < 1e-9
