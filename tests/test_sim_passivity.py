"""The double-support wrench distribution of the passivity law (sim.passivity).

References are independent of the code under test: the weighted least-norm problem solved
through its full KKT system, and the static ratio computed by hand from the same Jacobians.
"""

import numpy as np
import pinocchio as pin
import pytest

from sim.model import build_model
from sim.passivity import distribute_wrench
from sim.profile import load_profile

LOCAL = pin.ReferenceFrame.LOCAL


@pytest.fixture(scope="module")
def standing():
    """Base columns of both sole Jacobians at the standing pose and the gravity base wrench."""
    m = build_model(load_profile("default"))
    pm, data, q = m.pin_model, m.pin_model.createData(), m.q_stand
    pin.computeJointJacobians(pm, data, q)
    pin.updateFramePlacements(pm, data)
    Jb = [pin.getFrameJacobian(pm, data, pm.getFrameId(s), LOCAL)[:, :6] for s in m.sole_sites]
    g = pin.computeGeneralizedGravity(pm, data, q)
    return Jb, g[:6].copy()


def _kkt(Jb, F_b, share, length):
    """min sum f^T W f subject to sum Jb_i^T f_i = F_b, through the KKT system."""
    w = []
    for s in share:
        h = s + 1e-3
        w += [1.0 / h, 1.0 / h, 1.0, *(3 * [1.0 / (h * length**2)])]
    W = np.diag(w)
    A = np.hstack([J.T for J in Jb])
    K = np.block([[2 * W, A.T], [A, np.zeros((6, 6))]])
    sol = np.linalg.solve(K, np.r_[np.zeros(12), F_b])
    return sol[:12].reshape(2, 6)


@pytest.mark.parametrize("share", [(0.5, 0.5), (0.8, 0.2), (0.3, 0.7)])
def test_the_distribution_is_the_weighted_least_norm_solution(standing, share):
    Jb, F_b = standing
    f = distribute_wrench(Jb[0], Jb[1], F_b, share, 0.05)
    np.testing.assert_allclose(Jb[0].T @ f[0] + Jb[1].T @ f[1], F_b, atol=1e-9)
    np.testing.assert_allclose(f, _kkt(Jb, F_b, share, 0.05), rtol=1e-9, atol=1e-9)


def test_the_soles_carry_the_weight_with_forces_not_rolling_moments(standing):
    """Standing, CoM between the soles: the static ratio gives each sole its share of the
    whole base wrench (a roll moment of share x weight x half the stance width); the
    distribution balances the body with the two normal forces and near-zero moments."""
    Jb, F_b = standing
    f = distribute_wrench(Jb[0], Jb[1], F_b, (0.5, 0.5), 0.02)
    ratio = [np.linalg.solve(J.T, 0.5 * F_b) for J in Jb]
    weight = F_b[2]  # the base z axis is vertical when standing
    assert abs(ratio[0][3]) > 0.03 * 0.5 * weight  # the ratio's roll moment: > 3 cm lever
    for foot in (0, 1):
        assert abs(f[foot][3]) < 0.2 * abs(ratio[foot][3])
        assert f[foot][2] > 0.3 * weight


def test_a_sole_that_would_pull_carries_nothing(standing):
    Jb, F_b = standing
    lift = F_b.copy()
    lift[3] += 0.5 * F_b[2]  # a roll moment the soles can only carry by pulling on one
    f = distribute_wrench(Jb[0], Jb[1], lift, (0.5, 0.5), 0.02)
    loaded = int(np.argmax(f[:, 2]))
    assert np.all(f[1 - loaded] == 0.0) and f[loaded, 2] > 0.0
    np.testing.assert_allclose(Jb[loaded].T @ f[loaded], lift, atol=1e-9)
