"""The planning loop: warm-up, DDPC/LIP/nominal segments, failure counting, atomic G swap."""

import numpy as np
import pytest

from core import LEFT, ExoState
from core.errors import ConfigError
from core.hyper import PAPER_DEFAULTS
from core.model import DataDrivenModel
from core.planner_loop import Planner
from core.reference import ddpc_reference
from core.synthetic import PeriodicLipGait, lip_walk_data

GAIT = PeriodicLipGait().reference()


@pytest.fixture(scope="module")
def model():
    hp = PAPER_DEFAULTS
    mu, eta = lip_walk_data(hp.T, hp.dt, seed=4)
    return DataDrivenModel.fit(mu, eta, hp.t_ini, hp.N, ridge=hp.ridge)


def _states(t0, t1):
    """A 1 kHz stream following the nominal reference (left stance, phase = t)."""
    out = []
    for k in range(round((t1 - t0) * 1000)):
        t = t0 + k * 1e-3
        ref = ddpc_reference(GAIT, LEFT, t, 0.02, 1)
        eta, mu = ref.r_eta[0], ref.r_mu[0]
        out.append(ExoState(t=t, stance=LEFT, phase=t, eta=eta, mu=mu, com=np.r_[eta[:2], 0.8]))
    return out


def test_ddpc_warms_up_then_plans_on_the_grid(model):
    pl = Planner(GAIT, PAPER_DEFAULTS, "ddpc", model)
    outs = []
    for k, s in enumerate(_states(0.0, 0.5)):
        pl.observe(s)
        if k % 10 == 0:
            outs.append(pl.cycle(s))
    reasons = [o.reason for o in outs]
    assert reasons[:18] == ["warming_up"] * 18  # the 10th sample (0.02 s grid) is at 0.18 s
    assert set(reasons[18:]) == {"planned"}
    seg = outs[-1].segment
    assert seg.source == "ddpc" and seg.n == 20
    assert seg.t0 == pytest.approx(pl.sampler.last_t + 0.02)
    assert pl.counters.solves == len(outs) - 18 and pl.counters.failures == 0
    assert seg.seq == pl.counters.solves


def test_failures_are_counted_and_return_no_segment(model):
    pl = Planner(GAIT, PAPER_DEFAULTS.replace(max_iter=1), "ddpc", model)
    outs = [pl.cycle(s) for s in _states(0.0, 0.4)[::10]]
    failed = [o for o in outs if o.reason == "failed"]
    assert failed and all(o.segment is None for o in failed)
    assert pl.counters.failures == len(failed) == pl.counters.consecutive_failures
    assert pl.counters.statuses == {"maximum iterations reached": len(failed)}


def test_g_swap_is_atomic_between_cycles(model):
    pl = Planner(GAIT, PAPER_DEFAULTS, "ddpc", None)
    states = _states(0.0, 0.4)[::10]
    assert pl.cycle(states[0]).reason == "warming_up"  # no model yet
    prepared = pl.prepare(model)
    assert pl.model is None  # nothing changes before the next cycle
    pl.swap(prepared)
    assert pl.model is None
    for s in states[1:]:
        out = pl.cycle(s)
    assert pl.model is model and pl.counters.swaps == 1 and out.reason == "planned"
    with pytest.raises(ConfigError, match="other hyperparameters"):
        pl.swap(Planner(GAIT, PAPER_DEFAULTS.replace(Q=(1,) * 6), "ddpc").prepare(model))


def test_nominal_and_lip_modes():
    s = _states(0.3, 0.301)[0]
    nom = Planner(GAIT, mode="nominal").cycle(s)
    assert nom.reason == "nominal" and nom.segment.source == "nominal" and nom.result is None
    lip = Planner(GAIT, mode="lip")
    for st in _states(0.25, 0.3):
        lip.observe(st)
    out = lip.cycle(s)
    assert out.reason == "planned" and out.segment.source == "lip" and out.segment.n == 300
    with pytest.raises(ConfigError, match="unknown planner mode"):
        Planner(GAIT, mode="mpc")


def test_cycles_alone_cannot_sample_a_grid_finer_than_the_planner_period(model):
    from core import HARDWARE_SET

    pl = Planner(GAIT, HARDWARE_SET, "ddpc", None)  # dt 0.015 s vs 0.01 s cycles
    with pytest.raises(ConfigError, match="feed observe"):
        pl.cycle(_states(0.0, 0.01)[0])
    fed = Planner(GAIT, HARDWARE_SET, "ddpc", None)
    for s in _states(0.0, 0.05):
        fed.observe(s)
    assert fed.cycle(s).reason == "warming_up"
    np.testing.assert_allclose(fed.sampler.last_t, 0.045)
