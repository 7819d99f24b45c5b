"""The condensed DDPC QP: exact optimum, active bounds, typed failures, warm start safety."""

import numpy as np
import pytest

from core import (
    PAPER_DEFAULTS,
    ConfigError,
    DataDrivenModel,
    DataError,
    DDPCPlanner,
    SolverError,
)
from core.synthetic import lip_walk_data
from tests.bench.ddpc_naive import solve_uncondensed

INF = float("inf")
try:
    import daqp  # noqa: F401

    HAVE_DAQP = True
except ImportError:  # the optional fast solver
    HAVE_DAQP = False
TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000}


@pytest.fixture(scope="module")
def setup():
    hp = PAPER_DEFAULTS
    mu, eta = lip_walk_data(hp.T + 200, hp.dt, seed=3)
    model = DataDrivenModel.fit(mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N, ridge=1e-8)
    return model, mu, eta


def _problem(mu, eta, k, hp, offset=0.01):
    """Past window ending at k, reference = the recorded future shifted a little."""
    u_ini, y_ini = mu[k - hp.t_ini : k], eta[k - hp.t_ini : k]
    r_eta = eta[k : k + hp.N] + offset
    r_mu = mu[k : k + hp.N].copy()
    r_mu[:, 2:] = r_mu[:, :2] + (mu[k, 2:] - mu[k, :2])  # consistent foot offset
    wide_lb, wide_ub = np.full((hp.N, 4), -10.0), np.full((hp.N, 4), 10.0)
    return u_ini, y_ini, r_eta, r_mu, wide_lb, wide_ub


def _kkt_solution(model, hp, u_ini, y_ini, r_eta, r_mu, terminal=1.0):
    """Independent dense KKT solve of the equality-constrained eq. 6 (no inequality active);
    ``terminal`` multiplies Q on the last sample."""
    N = hp.N
    z = model.past_vector(u_ini, y_ini)
    Qb, Rb = np.kron(np.eye(N), hp.Q_matrix), np.kron(np.eye(N), hp.R_matrix)
    Qb[-6:, -6:] *= terminal
    n_mu, n_eta = 4 * N, 6 * N
    H = np.zeros((n_mu + n_eta,) * 2)
    H[:n_mu, :n_mu], H[n_mu:, n_mu:] = 2 * Rb, 2 * Qb
    g = np.concatenate([-2 * Rb @ r_mu.ravel(), -2 * Qb @ r_eta.ravel()])
    C = np.zeros((2 * N, n_mu))
    for k in range(N):
        for i in range(2):
            C[2 * k + i, 4 * k + 2 + i], C[2 * k + i, 4 * k + i] = 1.0, -1.0
    A = np.block([[-model.G_u, np.eye(n_eta)], [C, np.zeros((2 * N, n_eta))]])
    b = np.concatenate([model.G_past @ z, (r_mu[:, 2:] - r_mu[:, :2]).ravel()])
    K = np.block([[H, A.T], [A, np.zeros((A.shape[0],) * 2)]])
    sol = np.linalg.solve(K, np.concatenate([-g, b]))
    return sol[:n_mu].reshape(N, 4), sol[n_mu : n_mu + n_eta].reshape(N, 6)


SOLVERS = ["osqp", pytest.param("daqp", marks=pytest.mark.skipif(not HAVE_DAQP, reason="no daqp"))]


@pytest.mark.parametrize("solver", SOLVERS)
def test_unconstrained_optimum_matches_dense_kkt(setup, solver):
    model, mu, eta = setup
    hp = PAPER_DEFAULTS.replace(com_lb=(-INF,) * 6, com_ub=(INF,) * 6, solver=solver, **TIGHT)
    planner = DDPCPlanner(model, hp)
    args = _problem(mu, eta, 450, hp)
    res = planner.step(*args)
    assert res.ok and res.status == "solved"
    mu_kkt, eta_kkt = _kkt_solution(model, hp, *args[:4])
    np.testing.assert_allclose(res.mu, mu_kkt, atol=1e-7)
    np.testing.assert_allclose(res.eta, eta_kkt, atol=1e-7)
    # one CoP point: mu_R - mu_L is the reference foot offset
    np.testing.assert_allclose(res.mu[:, 2:] - res.mu[:, :2], args[3][:, 2:] - args[3][:, :2])
    assert res.cost == pytest.approx(
        np.sum((eta_kkt - args[2]) @ hp.Q_matrix * (eta_kkt - args[2]))
        + np.sum((mu_kkt - args[3]) @ hp.R_matrix * (mu_kkt - args[3])),
        rel=1e-6,
    )


def test_terminal_weight_matches_dense_kkt_and_pulls_the_plan_end_to_the_reference(setup):
    model, mu, eta = setup
    free = {"com_lb": (-INF,) * 6, "com_ub": (INF,) * 6, **TIGHT}
    hp = PAPER_DEFAULTS.replace(terminal_weight=50.0, **free)
    args = _problem(mu, eta, 450, hp, offset=0.03)
    res = DDPCPlanner(model, hp).step(*args)
    mu_kkt, eta_kkt = _kkt_solution(model, hp, *args[:4], terminal=50.0)
    np.testing.assert_allclose(res.mu, mu_kkt, atol=1e-7)
    np.testing.assert_allclose(res.eta, eta_kkt, atol=1e-7)
    ref = solve_uncondensed(model, hp, *args)  # the naive QP weights its own way
    np.testing.assert_allclose(ref.mu, mu_kkt, atol=1e-5)
    assert res.cost == pytest.approx(ref.cost, rel=1e-5)
    plain = DDPCPlanner(model, PAPER_DEFAULTS.replace(**free)).step(*args)
    end = lambda r: np.abs(r.eta[-1, [0, 1, 3, 4]] - args[2][-1, [0, 1, 3, 4]]).max()  # noqa: E731
    assert end(res) < end(plain)
    with pytest.raises(ConfigError, match="terminal_weight"):
        PAPER_DEFAULTS.replace(terminal_weight=0.0)


def test_soft_com_bounds_inactive_give_the_same_optimum(setup):
    model, mu, eta = setup
    hp_free = PAPER_DEFAULTS.replace(com_lb=(-INF,) * 6, com_ub=(INF,) * 6, **TIGHT)
    hp_soft = PAPER_DEFAULTS.replace(**TIGHT)  # +-0.5 m: inactive here
    args = _problem(mu, eta, 460, hp_soft)
    a = DDPCPlanner(model, hp_free).step(*args)
    b = DDPCPlanner(model, hp_soft).step(*args)
    np.testing.assert_allclose(a.mu, b.mu, atol=1e-7)
    assert b.slack_max < 1e-8


@pytest.mark.parametrize("solver", SOLVERS)
def test_active_cop_bounds_are_respected_and_match_the_uncondensed_problem(setup, solver):
    model, mu, eta = setup
    hp = PAPER_DEFAULTS.replace(**TIGHT)
    u_ini, y_ini, r_eta, r_mu, _, _ = _problem(mu, eta, 470, hp, offset=0.0)
    r_mu = r_mu + np.array([0.05, 0.05, 0.05, 0.05])  # pull the CoP outward
    d = r_mu[0, 2:] - r_mu[0, :2]
    h = np.array(hp.cop_half_extent) * 0.3
    lb = np.tile(np.r_[-h, -h + d], (hp.N, 1))
    ub = np.tile(np.r_[h, h + d], (hp.N, 1))
    res = DDPCPlanner(model, hp.replace(solver=solver)).step(u_ini, y_ini, r_eta, r_mu, lb, ub)
    assert res.ok
    assert (res.mu >= lb - 1e-7).all() and (res.mu <= ub + 1e-7).all()
    active = np.isclose(res.mu, ub, atol=1e-6) | np.isclose(res.mu, lb, atol=1e-6)
    assert active.sum() >= 10
    ref = solve_uncondensed(model, hp, u_ini, y_ini, r_eta, r_mu, lb, ub)
    assert ref.ok
    np.testing.assert_allclose(res.mu, ref.mu, atol=1e-6)
    assert res.cost == pytest.approx(ref.cost, rel=1e-6)


def test_active_soft_com_bound_is_pulled_in(setup):
    model, mu, eta = setup
    args = list(_problem(mu, eta, 480, PAPER_DEFAULTS, offset=0.0))
    lat = float(np.median(args[1][:, 1]))  # CoM y relative to the left foot
    lb = list(PAPER_DEFAULTS.com_lb)
    lb[1] = lat + 0.02  # demands the CoM 2 cm further than where it is
    hp = PAPER_DEFAULTS.replace(com_lb=tuple(lb), com_slack_weight=1e7)
    res = DDPCPlanner(model, hp).step(*args)
    free = DDPCPlanner(model, PAPER_DEFAULTS).step(*args)
    assert res.ok and res.slack_max > 0
    assert res.eta[5:, 1].min() > free.eta[5:, 1].min()


def test_infeasible_hard_bounds_give_a_typed_failure(setup):
    model, mu, eta = setup
    lb = list(PAPER_DEFAULTS.com_lb)
    lb[0] = 5.0  # CoM 5 m ahead of the left foot: impossible
    ub = list(PAPER_DEFAULTS.com_ub)
    ub[0] = 6.0
    hp = PAPER_DEFAULTS.replace(com_soft=False, com_lb=tuple(lb), com_ub=tuple(ub))
    planner = DDPCPlanner(model, hp)
    res = planner.step(*_problem(mu, eta, 450, hp))
    assert not res.ok and "infeasible" in res.status
    assert np.isnan(res.mu).all() and np.isnan(res.eta).all()
    with pytest.raises(SolverError) as err:
        res.raise_for_status()
    assert err.value.status == res.status
    with pytest.raises(SolverError):
        res.to_segment(t0=0.0)


@pytest.mark.skipif(not HAVE_DAQP, reason="no daqp")
def test_daqp_failure_is_typed_and_does_not_seed_the_next_solve(setup):
    model, mu, eta = setup
    lb = list(PAPER_DEFAULTS.com_lb)
    ub = list(PAPER_DEFAULTS.com_ub)
    hp = PAPER_DEFAULTS.replace(solver="daqp", com_soft=False)
    planner = DDPCPlanner(model, hp)
    good = _problem(mu, eta, 450, hp)
    first = planner.step(*good)
    lb[0], ub[0] = 5.0, 6.0
    bad = planner.step(*good, eta_lb=np.tile(lb, (hp.N, 1)), eta_ub=np.tile(ub, (hp.N, 1)))
    assert not bad.ok and bad.status == "primal infeasible"
    again = planner.step(*good, shift=0)
    np.testing.assert_allclose(again.mu, first.mu, atol=1e-9)


def test_failed_solve_does_not_corrupt_the_next_one(setup):
    model, mu, eta = setup
    hp = PAPER_DEFAULTS.replace(**TIGHT)
    planner = DDPCPlanner(model, hp)
    good = _problem(mu, eta, 450, hp)
    first = planner.step(*good)
    assert first.ok
    # an impossible CoP box at the reference offset: typed failure, nothing accepted
    bad = list(good)
    bad[4] = np.tile([1.0, 1.0, -1.0, -1.0], (hp.N, 1))
    bad[5] = bad[4] + 0.01
    failed = planner.step(*bad)
    assert not failed.ok and "infeasible" in failed.status
    # a solve stopped by the iteration limit fails inside OSQP, leaving a garbage iterate
    planner._qp._solver.update_settings(max_iter=1)
    perturbed = list(good)
    perturbed[2] = good[2] + 0.05
    stopped = planner.step(*perturbed, shift=0)
    assert not stopped.ok and stopped.status == "maximum iterations reached"
    planner._qp._solver.update_settings(max_iter=hp.max_iter)
    again = planner.step(*good, shift=0)
    fresh = DDPCPlanner(model, hp).step(*good)
    np.testing.assert_allclose(again.mu, fresh.mu, atol=1e-8)
    np.testing.assert_allclose(again.mu, first.mu, atol=1e-8)
    # warm-started from the accepted solution, not from the failed iterate
    assert again.iterations < fresh.iterations


def test_max_iter_failure_names_the_status(setup):
    model, mu, eta = setup
    planner = DDPCPlanner(model, PAPER_DEFAULTS.replace(max_iter=1))
    res = planner.step(*_problem(mu, eta, 450, PAPER_DEFAULTS))
    assert not res.ok and res.status == "maximum iterations reached"
    assert planner._last_x is None  # nothing accepted, nothing to warm-start from


def test_warm_start_from_shifted_solution_cuts_iterations(setup):
    model, mu, eta = setup
    hp = PAPER_DEFAULTS
    planner = DDPCPlanner(model, hp)
    iters = []
    for k in range(440, 460):
        res = planner.step(*_problem(mu, eta, k, hp), shift=1)
        assert res.ok
        iters.append(res.iterations)
    cold = [
        DDPCPlanner(model, hp).step(*_problem(mu, eta, k, hp)).iterations for k in range(441, 460)
    ]
    assert np.mean(iters[1:]) <= np.mean(cold)


def test_move_blocking_holds_the_cop_and_costs_quality(setup):
    model, mu, eta = setup
    args = _problem(mu, eta, 450, PAPER_DEFAULTS, offset=0.02)
    full = DDPCPlanner(model, PAPER_DEFAULTS.replace(**TIGHT)).step(*args)
    blocked_planner = DDPCPlanner(model, PAPER_DEFAULTS.replace(move_block=4, **TIGHT))
    blocked = blocked_planner.step(*args)
    assert blocked.ok and blocked_planner.size.n_var < DDPCPlanner(model).size.n_var
    held = (blocked.mu - args[3])[:, :2].reshape(5, 4, 2)  # the deviation is held per block
    np.testing.assert_allclose(held, np.repeat(held[:, :1], 4, axis=1), atol=1e-9)
    assert blocked.cost >= full.cost - 1e-9


def test_segment_and_input_checks(setup):
    model, mu, eta = setup
    planner = DDPCPlanner(model)
    args = _problem(mu, eta, 450, PAPER_DEFAULTS)
    seg = planner.step(*args, stamp=1.5).to_segment(t0=1.52, seq=7)
    assert seg.source == "ddpc" and seg.n == 20 and seg.seq == 7 and seg.stamp == 1.5
    assert seg.dt == PAPER_DEFAULTS.dt
    bad = list(args)
    bad[2] = args[2][:5]
    with pytest.raises(DataError, match="r_eta"):
        planner.step(*bad)
    bad = list(args)
    bad[4] = args[5] + 1.0
    with pytest.raises(DataError, match="mu_lb exceeds mu_ub"):
        planner.step(*bad)
    with pytest.raises(ConfigError, match="T_ini"):
        DDPCPlanner(model, PAPER_DEFAULTS.replace(N=21, T=500))


@pytest.mark.parametrize("solver", SOLVERS)
def test_hardware_set_plans_n100(solver):
    from core import HARDWARE_SET

    hp = HARDWARE_SET.replace(solver=solver)
    mu, eta = lip_walk_data(hp.T + 200, hp.dt, seed=5)
    model = DataDrivenModel.fit(mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N, ridge=1e-8)
    planner = DDPCPlanner(model, hp)
    assert planner.size.n_var == 2 * 20 + 4 * 20  # 20 held CoP deviations + 80 soft CoM rows
    res = planner.step(*_problem(mu, eta, hp.T + 50, hp))
    assert res.ok and res.mu.shape == (100, 4) and res.eta.shape == (100, 6)
    held = (res.mu - _problem(mu, eta, hp.T + 50, hp)[3])[:, :2].reshape(20, 5, 2)
    np.testing.assert_allclose(held, np.repeat(held[:, :1], 5, axis=1), atol=1e-9)


def test_qp_backends_reject_misuse():
    import scipy.sparse as sp

    from core.qp import OsqpQP, make_qp

    P = sp.identity(2, format="csc")
    A = sp.csc_matrix(np.array([[1.0, 1.0]]))
    with pytest.raises(ConfigError, match="unknown QP solver"):
        make_qp("gurobi", P, A, 0)
    qp = OsqpQP(P, A)
    z = np.zeros(2)
    with pytest.raises(DataError, match="exceed upper bounds"):
        qp.solve(z, np.array([1.0]), np.array([0.0]), z, np.zeros(1))
    with pytest.raises(DataError, match="NaN"):
        qp.solve(np.array([np.nan, 0.0]), np.zeros(1), np.ones(1), z, np.zeros(1))
    if HAVE_DAQP:
        with pytest.raises(ConfigError, match=r"\[I 0\]"):
            make_qp("daqp", P, A, 1)  # A does not start with the identity rows
