"""Lateral re-centring: the estimate, the planner offset, the QP with an output offset, and a
loop with the drift mechanism (plans start where the measurement is) that it bounds."""

import math

import numpy as np
import pytest

from core import PAPER_DEFAULTS, ConfigError, DataDrivenModel, DataError, DDPCPlanner
from core.ddpc_hook import DdpcHook, OnlineSpec
from core.recentre import LateralRecentring, RecentringSpec
from core.reference import GaitReference
from core.result import PlanResult
from core.synthetic import lip_walk_data
from core.types import LEFT, RIGHT, ExoState


def test_spec_is_validated_and_names_its_damping():
    for bad in ({"rate": 0.0}, {"time_constant": -1.0}, {"limit": math.inf}):
        with pytest.raises(ConfigError):
            RecentringSpec(**bad)
    spec = RecentringSpec(time_constant=0.5, rate=2.0)
    assert spec.damping_ratio == pytest.approx(0.5)


def test_estimate_is_a_first_order_low_pass_clipped_to_its_bound():
    spec = RecentringSpec(time_constant=0.5, rate=20.0, limit=0.03)
    rc = LateralRecentring(spec, dt=0.02, period=0.01)
    a = 0.02 / 0.52
    for n in range(1, 30):
        rc.update(0.01)
        assert rc.offset == pytest.approx(0.01 * (1 - (1 - a) ** n), rel=1e-12)
    rc.update(float("nan"))  # no reference (waiting for touchdown): unchanged
    assert rc.updates == 29
    for _ in range(500):
        rc.update(1.0)
    assert rc.offset == 0.03
    off = rc.planner_offset()
    assert rc.gain == pytest.approx(0.2)
    np.testing.assert_array_equal(off, [0, -0.2 * 0.03, 0, 0, -0.2 * 0.03, 0])
    rc.reset()
    assert rc.offset == 0.0


@pytest.fixture(scope="module")
def lti():
    hp = PAPER_DEFAULTS
    mu, eta = lip_walk_data(hp.T + 200, hp.dt, seed=3)
    return DataDrivenModel.fit(mu[: hp.T], eta[: hp.T], hp.t_ini, hp.N, ridge=1e-8), mu, eta


def test_planner_offset_is_the_reference_moved_the_other_way(lti):
    """eta = G(..) + d plans the CoP of the reference r_eta - d, and returns eta + d."""
    model, mu, eta = lti
    hp = PAPER_DEFAULTS.replace(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000)
    k = 450
    u_ini, y_ini = mu[k - hp.t_ini:k], eta[k - hp.t_ini:k]
    r_eta, r_mu = eta[k:k + hp.N] + 0.01, mu[k:k + hp.N].copy()
    r_mu[:, 2:] = r_mu[:, :2] + (mu[k, 2:] - mu[k, :2])
    lb, ub = np.full((hp.N, 4), -10.0), np.full((hp.N, 4), 10.0)
    d = np.array([0.0, -0.004, 0.0, 0.0, -0.004, 0.0])
    with_d = DDPCPlanner(model, hp).step(u_ini, y_ini, r_eta, r_mu, lb, ub, offset=d)
    moved = DDPCPlanner(model, hp).step(u_ini, y_ini, r_eta - d, r_mu, lb, ub)
    assert with_d.ok and moved.ok
    np.testing.assert_allclose(with_d.mu, moved.mu, atol=1e-8)
    np.testing.assert_allclose(with_d.eta, moved.eta + d, atol=1e-8)
    with pytest.raises(DataError):
        DDPCPlanner(model, hp).step(u_ini, y_ini, r_eta, r_mu, lb, ub, offset=np.zeros(5))


class _StartsAtTheMeasurement:
    """Stands in for the QP with the drift mechanism: the plan's CoM starts at the last
    measured sample plus the offset it is given, plus a small systematic replan error."""

    bias = 2e-4  # m per plan, sideways

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift=1, stamp=0.0, offset=None,
             **_):
        eta = np.repeat(y_ini[-1:], len(r_eta), axis=0)
        eta[:, [1, 4]] += self.bias
        if offset is not None:
            eta += offset
        return PlanResult("solved", True, r_mu, eta, 0.0, 1, 1e-4, 1e-4, 0.0, 0.0, 0.0,
                          0.02, "ddpc", stamp)


def _walk(recentring):
    """10 s of 1 s steps with a zero reference: the CoM follows each plan's start (the IK)."""
    z = np.zeros((3, 8))
    gait = GaitReference(0.15, 0.2, 1.0, 0.85, z, z, z, z)
    hook = DdpcHook(gait, PAPER_DEFAULTS, online=OnlineSpec(collect_until=1e9),
                    active_from_step=1, recentring=recentring)
    hook.planner = _StartsAtTheMeasurement()
    y, ys = 0.0, []
    for k in range(1000):
        t = 0.01 * k
        step = int(t + 1e-9)
        stance = LEFT if step % 2 == 0 else RIGHT
        s = ExoState(t=t, mode="walking", stance=stance, phase=t - step, step_index=step,
                     eta=np.array([0.0, y, 0.0, 0.0, y, 0.0]), mu=np.zeros(4))
        hook.observe(s)
        seg = hook(s)
        if seg is not None:
            y = float(seg.eta[1, 1])  # the CoM follows the plan's start (its first sample)
        ys.append(y)
    return np.array(ys)


def test_recentring_bounds_the_drift_of_plans_that_start_at_the_measurement():
    free = _walk(None)
    held = _walk(RecentringSpec(time_constant=0.5, rate=20.0))
    assert free[-1] > 0.08  # 2e-4 m per new sample (50 per second): walks away
    assert abs(held[-1]) < 0.01 and np.abs(held[500:]).max() < 0.01
