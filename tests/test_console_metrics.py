"""Session metrics: exact values on hand-made samples, independent of batching."""

import itertools

import numpy as np
import pytest

from console.metrics import MODE_CODES, MetricsAccumulator
from core.types import Fault

W, S = MODE_CODES["walking"], MODE_CODES["standing"]


def _samples(n=11):
    t = np.arange(n) * 0.01
    eta = np.zeros((n, 6))
    eta[:, 0] = 0.002  # 2 mm off the reference in one coordinate
    ref = np.zeros((n, 6))
    ref[0] = np.nan  # no plan yet at the first sample
    com_x = np.linspace(0.0, 0.1, n)
    mode = np.array([S] + [W] * (n - 2) + [S])
    faults = np.zeros(n, dtype=int)
    faults[5:7] = Fault.ESTOP
    faults[8:] = Fault.FALL | Fault.ESTOP
    steps = np.array([0] * 4 + [1] * 4 + [2] * (n - 8))
    return t, eta, ref, com_x, mode, faults, steps


def test_metrics_exact_values():
    acc = MetricsAccumulator()
    acc.add_batch(*_samples())
    m = acc.result()
    assert m.samples == 11 and m.steps == 2
    assert m.duration_s == pytest.approx(0.1, abs=1e-12)
    assert m.distance_m == pytest.approx(0.1, abs=1e-15)
    # samples 1..9 walk, each covering the 10 ms before it
    assert m.walking_s == pytest.approx(0.09, abs=1e-12)
    assert m.tracking_error == pytest.approx(9 * 0.002**2 * 0.01, abs=2e-15)
    assert m.estops == 2 and m.falls == 1


@pytest.mark.parametrize("cuts", [(1,), (3, 7), (1, 2, 3, 4, 5, 6, 7, 8, 9, 10)])
def test_metrics_do_not_depend_on_batching(cuts):
    cols = _samples()
    whole = MetricsAccumulator()
    whole.add_batch(*cols)
    parts = MetricsAccumulator()
    edges = [0, *cuts, len(cols[0])]
    for a, b in itertools.pairwise(edges):
        parts.add_batch(*(c[a:b] for c in cols))
    assert parts.result() == whole.result()


def test_empty_batch_is_ignored():
    acc = MetricsAccumulator()
    acc.add_batch(*(c[:0] for c in _samples()))
    assert acc.result().samples == 0
