"""sim.tasks.DeviationFilter: the low-pass and bound a planner's CoM deviation passes through."""

import numpy as np
import pytest

from core.errors import ConfigError
from sim.controller import ControllerConfig
from sim.tasks import DeviationFilter


def test_step_response_is_critically_damped_and_bounded_in_rate():
    f = DeviationFilter(0.05, 1.0, 1e-4)
    target = np.array([0.01, -0.004])
    for _ in range(1000):  # 0.1 s = 2 time constants
        f.update(target)
    w, t = 20.0, 0.1
    analytic = target * (1.0 - (1.0 + w * t) * np.exp(-w * t))  # no overshoot
    assert f.d == pytest.approx(analytic, rel=2e-3)
    # Peak rate of a critically damped step: w e^-1 |step|.
    assert np.abs(f.d_dot).max() <= w * np.exp(-1.0) * 0.01 * 1.01


def test_bound_clips_and_stops_outward_rate_and_none_decays():
    f = DeviationFilter(0.02, 0.005, 1e-3)
    for _ in range(300):
        f.update(np.array([0.05, -0.001]))
    assert f.clipped
    assert f.d[0] == 0.005 and f.d_dot[0] == 0.0
    assert f.d[1] == pytest.approx(-0.001, abs=1e-6)
    for _ in range(1000):
        f.update(None)
    assert np.abs(f.d).max() < 1e-9 and not f.clipped
    f.reset()
    assert not f.d.any() and not f.d_dot.any()


@pytest.mark.parametrize("name", ["plan_release", "plan_deviation_limit"])
def test_config_rejects_non_positive(name):
    with pytest.raises(ConfigError, match=name):
        ControllerConfig(**{name: 0.0})


def test_plan_filter_zero_is_the_direct_coupling_and_negative_is_refused():
    assert ControllerConfig().plan_filter == 0.08  # the filter stays the default
    assert ControllerConfig(plan_filter=0.0).plan_filter == 0.0
    with pytest.raises(ConfigError, match="plan_filter"):
        ControllerConfig(plan_filter=-0.01)


def test_counts_the_planned_updates_held_at_the_bound():
    target = np.array([0.05, -0.001])
    free = DeviationFilter(0.02, np.inf, 1e-3)
    first = next(k for k in range(300) if (free.update(target), abs(free.d[0]) > 0.005)[1])
    f = DeviationFilter(0.02, 0.005, 1e-3)
    assert f.clipped_fraction is None
    for _ in range(300):
        f.update(target)
    for _ in range(50):
        f.update(None)  # no plan: not counted
    # Once at the bound, a target beyond it keeps every later update there.
    assert (f.planned_ticks, f.clipped_ticks) == (300, 300 - first)
    assert f.clipped_fraction == pytest.approx((300 - first) / 300)
