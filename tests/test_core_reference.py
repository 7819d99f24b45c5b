"""Bezier curves and the paper's phase-indexed references, against hand-computed cases."""

import numpy as np
import pytest

from core import LEFT, RIGHT, DataError
from core.bezier import bezier_derivative, bezier_eval, bezier_fit, phase
from core.reference import GaitReference, ddpc_reference, horizon_phases, nominal_segment


def test_bezier_endpoints_and_linear_case():
    alpha = np.array([[0.0, 1.0, 2.0, 3.0]])  # equally spaced -> B(tau) = 3 tau
    np.testing.assert_allclose(bezier_eval(alpha, 0.4), [1.2])
    np.testing.assert_allclose(bezier_derivative(alpha, np.array([0.1, 0.9])), [[3.0], [3.0]])
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 8))
    np.testing.assert_allclose(bezier_eval(a, 0.0), a[:, 0])
    np.testing.assert_allclose(bezier_eval(a, 1.0), a[:, -1])


@pytest.mark.parametrize("order", [1, 2])
def test_bezier_derivative_matches_finite_differences(order):
    a = np.random.default_rng(1).normal(size=(2, 8))
    tau = np.linspace(0.05, 0.95, 7)
    h = 1e-4
    if order == 1:
        fd = (bezier_eval(a, tau + h) - bezier_eval(a, tau - h)) / (2 * h)
    else:
        fd = (bezier_eval(a, tau + h) - 2 * bezier_eval(a, tau) + bezier_eval(a, tau - h)) / h**2
    np.testing.assert_allclose(bezier_derivative(a, tau, order), fd, rtol=1e-5, atol=1e-5)


def test_bezier_fit_recovers_curve_and_rejects_bad_input():
    a = np.random.default_rng(2).normal(size=(3, 8))
    tau = np.linspace(0, 1, 50)
    np.testing.assert_allclose(bezier_fit(tau, bezier_eval(a, tau), 7), a, atol=1e-9)
    with pytest.raises(DataError):
        bezier_fit(tau[:5], bezier_eval(a, tau[:5]), 7)
    with pytest.raises(DataError):
        bezier_fit(tau, np.full((50, 3), np.nan), 7)


def test_phase():
    assert phase(1.5, 1.0, 1.0) == pytest.approx(0.5)
    assert phase(3.0, 1.0, 1.0) == 1.0
    assert phase(3.0, 1.0, 1.0, clip=False) == pytest.approx(2.0)
    with pytest.raises(DataError):
        phase(0.0, 0.0, 0.0)


def _linear(p0, p1):
    """Degree-1 Bezier from p0 to p1 (3D)."""
    return np.stack([p0, p1], axis=1).astype(float)


GAIT = GaitReference(
    step_length=0.1,
    step_width=0.2,
    duration=1.0,
    com_height=0.85,
    alpha_com=_linear([-0.05, -0.1, 0.85], [0.05, -0.1, 0.85]),
    alpha_swing=_linear([-0.1, -0.2, 0.0], [0.1, -0.2, 0.0]),
    alpha_pelvis=np.zeros((3, 2)),
    alpha_swing_rot=np.zeros((3, 2)),
)


def test_horizon_crosses_into_next_step():
    tau, st = horizon_phases(LEFT, 0.9, 0.05, 4, 1.0)
    np.testing.assert_allclose(tau, [0.9, 0.95, 1.0, 0.05], atol=1e-12)
    np.testing.assert_array_equal(st, [LEFT, LEFT, LEFT, RIGHT])


def test_ddpc_reference_left_stance_hand_computed():
    ref = ddpc_reference(GAIT, LEFT, 0.5, 0.02, 1)
    # tau 0.5: CoM rel left (0, -0.1, 0.85); swing (right) at (0, -0.2, 0) rel left.
    np.testing.assert_allclose(ref.r_eta[0], [0, -0.1, 0.85, 0, 0.1, 0.85], atol=1e-12)
    # Left stance: CoP on the left sole -> rel left 0, rel right = -p_sw = (0, 0.2).
    np.testing.assert_allclose(ref.r_mu[0], [0, 0, 0, 0.2], atol=1e-12)


def test_ddpc_reference_right_stance_is_mirror():
    ref = ddpc_reference(GAIT, RIGHT, 0.0, 0.02, 1)
    # Right stance tau 0: CoM rel right (-0.05, 0.1, 0.85); swing (left) at (-0.1, 0.2, 0).
    np.testing.assert_allclose(ref.r_eta[0, 3:], [-0.05, 0.1, 0.85], atol=1e-12)
    np.testing.assert_allclose(ref.r_eta[0, :3], [0.05, -0.1, 0.85], atol=1e-12)
    np.testing.assert_allclose(ref.r_mu[0], [0.1, -0.2, 0, 0], atol=1e-12)


def test_reference_is_continuous_in_world_across_the_switch():
    # Just before and just after the switch the CoM relative to the (fixed) left foot agrees.
    ref = ddpc_reference(GAIT, RIGHT, 0.999, 0.002, 2)
    assert ref.stance.tolist() == [RIGHT, LEFT]
    np.testing.assert_allclose(ref.r_eta[0, :3], ref.r_eta[1, :3], atol=2e-3)


def test_nominal_segment_and_dict_round_trip():
    seg = nominal_segment(GAIT, LEFT, 0.2, t0=3.0, dt=0.02, n=20)
    assert seg.n == 20 and seg.source == "nominal" and seg.t0 == 3.0
    g2 = GaitReference.from_dict(GAIT.to_dict())
    np.testing.assert_array_equal(g2.alpha_com, GAIT.alpha_com)
    with pytest.raises(DataError):
        GaitReference.from_dict({"step_length": 0.1})
