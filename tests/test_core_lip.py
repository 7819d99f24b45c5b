"""LIP-MPC baseline: exact discretisation, closed-form prediction, conversion to eta/mu."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from core import LEFT, LIPMPC, RIGHT, AnchorFrame, DataError, ExoState, LIPConfig
from core.lip_mpc import lip_matrices, lip_state_from
from core.synthetic import PeriodicLipGait

TIGHT = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000}


def _closed_form(c0, v0, p, t, z=0.8):
    w = math.sqrt(9.81 / z)
    return (
        p + (c0 - p) * math.cosh(w * t) + v0 / w * math.sinh(w * t),
        (c0 - p) * w * math.sinh(w * t) + v0 * math.cosh(w * t),
    )


def test_discretisation_is_exact():
    A, B = lip_matrices(0.8, 0.01)
    c, v = _closed_form(0.03, -0.2, 0.01, 0.01)
    np.testing.assert_allclose(A @ [0.03, -0.2] + B * 0.01, [c, v], rtol=1e-14)
    # and against the matrix exponential of the continuous system with the input as a state
    w2 = 9.81 / 0.8
    M = np.array([[0, 1, 0], [w2, 0, -w2], [0, 0, 0]])
    E = expm(M * 0.01)
    np.testing.assert_allclose(A, E[:2, :2], rtol=1e-12)
    np.testing.assert_allclose(B, E[:2, 2], rtol=1e-12)


def _gait_problem(t0, N=300, dt=0.01, perturb=(0.005, 0.0)):
    gait = PeriodicLipGait()
    c0, v0, f0 = gait.evaluate(np.array([t0]))
    tt = t0 + dt * np.arange(1, N + 1)
    r_com, _, _ = gait.evaluate(tt)
    _, _, foot = gait.evaluate(tt - dt)  # CoP held during interval k: foothold at its start
    anchor = f0[0]
    x0 = np.r_[c0[0] - anchor + perturb, v0[0]]
    return gait, x0, r_com - anchor, foot - anchor, tt


def test_prediction_matches_the_closed_form_lip_solution():
    mpc = LIPMPC(LIPConfig(**TIGHT))
    _, x0, r_com, foot, _ = _gait_problem(0.3)
    h = np.array([0.13, 0.05])
    sol = mpc.solve(x0, r_com, foot, foot - h, foot + h)
    assert sol.ok
    w = mpc.config.omega
    assert np.abs(sol.slack).max() < 1e-4  # capturable: only the quadratic penalty's leak
    # The plan is the LIP from x0 with its DCM moved by the slack. Propagate the continuous
    # LIP with the planned CoP held on each interval from there; over the first 1 s only: a
    # residual e of the stability constraint grows as e exp(omega t) / 2.
    c, v = x0[:2] - sol.slack / 2, x0[2:] - w * sol.slack / 2
    for k in range(100):
        for a in range(2):
            c[a], v[a] = _closed_form(c[a], v[a], sol.cop[k, a], mpc.config.dt)
        np.testing.assert_allclose(sol.com[k], c, atol=1e-7)
    # and every interval of the whole horizon is one exact LIP step of the planned state
    X, P = sol.states, sol.cop
    for k in range(mpc.config.N - 1):
        for a in range(2):
            cn, vn = _closed_form(X[k, 2 * a], X[k, 2 * a + 1], P[k + 1, a], mpc.config.dt)
            np.testing.assert_allclose(X[k + 1, 2 * a : 2 * a + 2], [cn, vn], atol=1e-9)
    assert (sol.cop >= foot - h - 1e-7).all() and (sol.cop <= foot + h + 1e-7).all()


def test_tracks_a_consistent_lip_gait():
    mpc = LIPMPC()
    _, x0, r_com, foot, _ = _gait_problem(0.3, perturb=(0.0, 0.0))
    h = np.array([0.13, 0.05])
    sol = mpc.solve(x0, r_com, foot, foot - h, foot + h)
    assert sol.ok
    assert np.abs(sol.com - r_com).max() < 2e-3
    assert np.abs(sol.cop - foot).max() < 2e-2


def test_plan_converts_to_eta_mu_with_feet_along_the_horizon():
    mpc = LIPMPC()
    gait, x0, r_com, foot, tt = _gait_problem(0.3)
    N = mpc.config.N
    stance = gait.stance(tt - 0.01)
    other = foot + np.c_[np.full(N, gait.length / 2), np.where(stance == LEFT, -0.2, 0.2)]
    feet_l = np.where((stance == LEFT)[:, None], foot, other)
    feet_r = np.where((stance == LEFT)[:, None], other, foot)
    frame = AnchorFrame(stance=stance, feet_l=feet_l, feet_r=feet_r)
    r_eta = np.c_[r_com - feet_l, np.full(N, 0.8), r_com - feet_r, np.full(N, 0.8)]
    r_mu = np.c_[foot - feet_l, foot - feet_r]
    res = mpc.plan(x0, frame, r_eta, r_mu, np.array([0.13, 0.05]), stamp=2.0)
    assert res.ok and res.source == "lip" and res.dt == 0.01
    np.testing.assert_allclose(res.eta[:, 0:2] - res.eta[:, 3:5], feet_r - feet_l, atol=1e-12)
    np.testing.assert_allclose(res.mu[:, 2:] - res.mu[:, :2], feet_l - feet_r, atol=1e-12)
    np.testing.assert_allclose(res.eta[:, 2], 0.8)
    assert res.to_segment(t0=2.01).n == N


def test_state_from_exo_state():
    st = ExoState(stance=RIGHT, eta=np.array([0.1, -0.1, 0.8, 0.05, 0.1, 0.8]))
    np.testing.assert_allclose(lip_state_from(st, [0.2, -0.1, 0.0]), [0.05, 0.1, 0.2, -0.1])
    with pytest.raises(DataError):
        lip_state_from(st, [np.nan, 0.0])


def test_failure_is_typed():
    mpc = LIPMPC(LIPConfig(max_iter=1))
    _, x0, r_com, foot, _ = _gait_problem(0.3)
    h = np.array([0.13, 0.05])
    sol = mpc.solve(x0, r_com, foot, foot - h, foot + h)
    assert not sol.ok and sol.qp.status == "maximum iterations reached"


def test_anchor_frame_follows_the_footholds_across_switches():
    gait = PeriodicLipGait()
    ref_gait = gait.reference()
    from core.lip_frame import anchor_frame
    from core.reference import ddpc_reference

    ref = ddpc_reference(ref_gait, LEFT, 0.5, 0.01, 300)  # 0.5 .. 3.49 s: three switches
    frame = anchor_frame(ref, ref_gait)
    t = 0.5 + 0.01 * np.arange(300)
    _, _, foot = gait.evaluate(t - 1e-9)  # the reference keeps tau = 1 in the ending step
    anchor = gait.evaluate(np.array([0.5]))[2][0]
    np.testing.assert_allclose(frame.stance_pos, foot - anchor, atol=1e-9)
    assert list(np.unique(frame.stance)) == [LEFT, RIGHT]


def test_frame_from_swing_equals_the_stepwise_foothold_sum():
    # The hook's frame: each new stance sole lands on the previous point's swing target. The
    # vectorised sum must give exactly what the step-by-step loop gives (same sums in order).
    from core.lip_frame import frame_from_swing
    from core.reference import ddpc_reference

    ref = ddpc_reference(PeriodicLipGait().reference(), RIGHT, 0.7, 0.01, 300)
    n = ref.stance.size
    ps = np.zeros((n, 2))
    for k in range(1, n):
        ps[k] = ps[k - 1] + (ref.swing[k - 1, :2] if ref.stance[k] != ref.stance[k - 1] else 0.0)
    other = ps + ref.swing[:, :2]
    left = (ref.stance == LEFT)[:, None]
    frame = frame_from_swing(ref.stance, ref.swing)
    assert np.array_equal(frame.feet_l, np.where(left, ps, other))
    assert np.array_equal(frame.feet_r, np.where(left, other, ps))
    assert np.count_nonzero(np.diff(ref.stance)) == 3  # 0.7 .. 3.69 s: three switches
    with pytest.raises(DataError, match="stances"):
        frame_from_swing(ref.stance, ref.swing[:-1])


def test_uncapturable_state_is_solved_and_its_gap_is_the_slack():
    # DCM 5 cm beyond the CoP box that holds for the whole horizon: the stability weights sum
    # to 1, so the best capture puts every CoP on the edge and misses by exactly 5 cm. The old
    # (c, v) sparse form answered "primal infeasible" here (iterate |c| ~ 2e9 m, measured).
    mpc = LIPMPC(LIPConfig(**TIGHT))
    N, w, h = mpc.config.N, mpc.config.omega, np.array([0.13, 0.05])
    x0 = np.array([0.0, 0.0, 0.0, (h[1] + 0.05) * w])  # xi_y = 0.10 m, the box ends at 0.05
    r = np.zeros((N, 2))
    r[:, 1] = h[1]
    r_com = r + np.array([0.0, 1.0])
    sol = mpc.solve(x0, r_com, r, np.tile(-h, (N, 1)), np.tile(h, (N, 1)))
    assert sol.ok
    np.testing.assert_allclose(sol.slack, [0.0, 0.05], atol=1e-7)
    np.testing.assert_allclose(sol.cop[:, 1], h[1], atol=1e-7)
    assert np.abs(sol.com).max() < 0.2  # the plan stays bounded (it is the captured pendulum)


def test_dense_dcm_maps_match_the_sparse_solution():
    from core.lip_mpc import dcm_condensed

    mpc = LIPMPC(LIPConfig(**TIGHT))
    _, x0, r_com, foot, _ = _gait_problem(0.7)
    h = np.array([0.13, 0.05])
    sol = mpc.solve(x0, r_com, foot, foot - h, foot + h)
    Xi, S, bk = dcm_condensed(mpc.config)
    w = mpc.config.omega
    s0 = x0[:2] - x0[2:] / w
    xi, s = sol.cop.T @ Xi[1:].T, sol.cop.T @ S.T + s0[:, None] * bk
    np.testing.assert_allclose(sol.com.T, 0.5 * (xi + s), atol=1e-9)
    np.testing.assert_allclose(sol.states[:, 1::2].T, 0.5 * w * (xi - s), atol=1e-8)
    np.testing.assert_allclose(Xi[0].sum(), 1.0, rtol=1e-12)  # xi_0: a convex combination
    np.testing.assert_allclose(x0[:2] + x0[2:] / w - sol.cop.T @ Xi[0], sol.slack, atol=1e-9)
