"""Session metrics: exact values on hand-made rows, independent of batching."""

import itertools

import numpy as np
import pytest

from console.lean import MODE_CODES, Footholds, Rows
from console.metrics import MetricsAccumulator
from core.types import Fault

W, S, ST, F = (MODE_CODES[k] for k in ("walking", "standing", "stopping", "fallen"))


def _rows(n=11):
    t = np.arange(n, dtype=np.int64) * 10_000_000  # 10 ms apart
    eta = np.zeros((n, 6))
    eta[:, 0] = 0.002  # 2 mm off the reference in one coordinate
    ref = np.zeros((n, 6))
    ref[1] = np.nan  # no plan at the second row
    mu = np.zeros((n, 4))
    mu[:, 0], mu[:, 1] = 0.01, -0.004  # CoP rel. left foot
    mu[:, 2], mu[:, 3] = 0.03, 0.006  # CoP rel. right foot
    flags = np.zeros((n, 5), dtype=np.int64)
    flags[:, 0] = ([S] + [W] * (n - 3) + [ST, F])[:n]
    flags[:, 1] = ([0] * 5 + [1] * (n - 5))[:n]  # right stance from row 5
    flags[:, 2] = ([0] * 4 + [1] * 4 + [2] * (n - 8))[:n]
    flags[5:7, 3] = Fault.ESTOP
    flags[8:, 3] = Fault.FALL | Fault.ESTOP
    flags[:, 4] = ([1] * 6 + [2] * (n - 6))[:n]
    return Rows(t, eta, ref, mu, flags)


def _part(r, a, b):
    return Rows(r.t_ns[a:b], r.eta[a:b], r.ref[a:b], r.mu[a:b], r.flags[a:b])


def test_metrics_exact_values():
    acc = MetricsAccumulator()
    acc.add(_rows())
    m = acc.result()
    assert m.rows == 11 and m.steps == 2
    assert m.duration_s == pytest.approx(0.1, abs=1e-12)
    # intervals take the earlier row's mode: rows 1..9 walk or stop -> 9 intervals of 10 ms
    assert m.walking_s == pytest.approx(0.09, abs=1e-12)
    assert m.uptime_s == pytest.approx(0.10, abs=1e-12)  # every interval before the fall
    # error counted on walking rows with a plan: rows 2..9 (row 1 has none)
    assert m.tracking_error == pytest.approx(8 * 0.002**2 * 0.01, abs=2e-15)
    # stance CoP: left rows 1..4 (x 10 mm, y -4 mm), right rows 5..9 (30 mm, 6 mm)
    assert m.cop_offset_x_m == pytest.approx((4 * 0.01 + 5 * 0.03) / 9, abs=1e-12)
    assert m.cop_offset_y_m == pytest.approx((4 * -0.004 + 5 * 0.006) / 9, abs=1e-12)
    assert m.estops == 2 and m.falls == 1 and m.faults["ESTOP"] == 2
    assert m.faults["PLANNER_LOST"] == 0
    assert m.walk_start_s == pytest.approx(0.01, abs=1e-12)
    assert m.walking_by_config == pytest.approx({1: 0.05, 2: 0.04}, abs=1e-12)


@pytest.mark.parametrize("cuts", [(1,), (3, 7), (1, 2, 3, 4, 5, 6, 7, 8, 9, 10)])
def test_metrics_do_not_depend_on_batching(cuts):
    rows = _rows()
    whole = MetricsAccumulator()
    whole.add(rows)
    parts = MetricsAccumulator()
    edges = [0, *cuts, len(rows)]
    for a, b in itertools.pairwise(edges):
        parts.add(_part(rows, a, b))
    assert parts.result() == whole.result()


def test_distance_is_the_path_of_the_feet_midpoint_while_walking():
    # stand, walk 3 steps of 0.12 m (midpoint moves 0.06 m then 0.12 m then 0.06 m), stand
    mids = [0.0, 0.06, 0.18, 0.24, 0.24]
    modes = [W, W, W, S, W]  # walking again at the last: the restart below must not count
    feet = np.array([[m, 0.1, 0.0, m, -0.1, 0.0] for m in mids])
    h = Footholds(np.arange(5, dtype=np.int64), feet, np.array(modes), np.zeros(5, np.int64))
    acc = MetricsAccumulator()
    acc.add_footholds(h)
    assert acc.result().distance_m == pytest.approx(0.24, abs=1e-9)
    # a device restart (new epoch) puts the feet back at the origin: no distance from that jump
    feet2 = np.array([[0.0, 0.1, 0.0, 0.0, -0.1, 0.0], [0.12, 0.1, 0.0, 0.0, -0.1, 0.0]])
    acc.add_footholds(Footholds(np.array([10, 11]), feet2, np.array([W, S]), np.array([1, 1])))
    assert acc.result().distance_m == pytest.approx(0.30, abs=1e-9)


def test_steps_count_increments_only():
    """A device restart resets its step counter: no negative steps."""
    r = _rows(6)
    r.flags[:, 2] = [5, 6, 7, 0, 1, 1]
    acc = MetricsAccumulator()
    acc.add(r)
    assert acc.result().steps == 3


def test_empty_batch_is_ignored():
    acc = MetricsAccumulator()
    acc.add(_part(_rows(), 0, 0))
    m = acc.result()
    assert m.rows == 0 and m.walking_s == 0 and m.cop_offset_x_m is None
    assert m.as_dict()["cop_offset_x_m"] is None
