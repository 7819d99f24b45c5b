"""Grid sampling of the 1 kHz state stream."""

import numpy as np
import pytest

from core.errors import ConfigError, DataError
from core.sampler import GridSampler


def _feed(s, t0, t1, period=0.001):
    taken = []
    for k in range(round((t1 - t0) / period)):
        t = t0 + k * period
        if s.push(t, np.full(4, t), np.full(6, -t)):
            taken.append(t)
    return np.array(taken)


def test_samples_on_the_dt_grid_without_drift():
    s = GridSampler(0.015, capacity=20)
    taken = _feed(s, 0.0, 1.0)
    np.testing.assert_allclose(np.diff(taken), 0.015, atol=1e-9)
    assert s.count == taken.size == 67 and s.run == 67 and s.gaps == 0
    mu, eta = s.window(20)
    np.testing.assert_allclose(mu[:, 0], taken[-20:])
    np.testing.assert_allclose(eta[:, 5], -taken[-20:])
    with pytest.raises(ValueError):
        mu[0, 0] = 1.0  # read-only view


def test_window_is_a_view_of_a_fixed_buffer():
    s = GridSampler(0.02, capacity=10)
    _feed(s, 0.0, 0.5)
    mu1, _ = s.window(10)
    _feed(s, 0.5, 0.7)
    mu2, _ = s.window(10)
    assert mu1.base is mu2.base  # no allocation per sample: same buffer
    np.testing.assert_allclose(mu2[-1, 0], 0.68)


def test_a_gap_restarts_the_grid():
    s = GridSampler(0.02, capacity=10)
    _feed(s, 0.0, 0.3)
    assert s.ready(10)
    _feed(s, 0.5, 0.6)  # 0.2 s without states
    assert s.gaps == 1 and s.run == 5 and not s.ready(10)
    with pytest.raises(DataError, match="only 5 grid samples"):
        s.window(10)


def test_bad_input():
    with pytest.raises(ConfigError):
        GridSampler(0.0, 10)
    s = GridSampler(0.02, 4)
    s.push(1.0, np.zeros(4), np.zeros(6))
    with pytest.raises(DataError, match="non-decreasing"):
        s.push(0.5, np.zeros(4), np.zeros(6))
    with pytest.raises(DataError, match="non-finite"):
        s.push(1.1, np.full(4, np.nan), np.zeros(6))
