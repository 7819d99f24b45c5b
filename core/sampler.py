"""A ring buffer turning the 1 kHz state stream into the dt-grid (mu, eta) samples of DDPC.

The data-driven model works on samples spaced dt (e.g. 0.02 s = every 20th control tick).
:class:`GridSampler` takes the first state at or after each grid time, keeps the last
``capacity`` samples without allocating per tick (each sample is written twice into a buffer
of twice the capacity, so the newest ``n`` samples are always one contiguous view), and
restarts the grid when the stream has a gap (lost ticks, a paused device): the samples
before a gap are not on the same grid, so :attr:`run` counts only those after it.
"""

from __future__ import annotations

import math

import numpy as np

from core.errors import ConfigError, DataError
from core.types import ETA_DIM, MU_DIM

__all__ = ["GridSampler"]


class GridSampler:
    """Samples (mu, eta) on a uniform dt grid from a faster state stream.

    Args:
        dt: Grid spacing [s].
        capacity: Samples kept (>= the longest window needed, e.g. T_ini or T) [-].
        gap_factor: A stream step longer than ``gap_factor * dt`` restarts the grid [-].
        tol: Timing tolerance for reaching a grid time [s].
    """

    def __init__(self, dt: float, capacity: int, gap_factor: float = 1.5, tol: float = 1e-6):
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"sampler dt must be finite and > 0 s, got {dt}")
        if capacity < 1:
            raise ConfigError(f"sampler capacity must be >= 1, got {capacity}")
        if gap_factor <= 1.0:
            raise ConfigError(f"gap_factor must be > 1, got {gap_factor}")
        self.dt, self.capacity = float(dt), int(capacity)
        self.gap_factor, self.tol = float(gap_factor), float(tol)
        self._mu = np.zeros((2 * capacity, MU_DIM))
        self._eta = np.zeros((2 * capacity, ETA_DIM))
        self._head = 0  # next write slot in [0, capacity)
        self.count = 0
        """Samples taken since construction [-]."""
        self.run = 0
        """Consecutive samples on the current grid (reset by a gap) [-]."""
        self.gaps = 0
        """Grid restarts caused by gaps in the stream [-]."""
        self.last_t = -math.inf
        """Device time of the newest sample [s]."""
        self._next_t = -math.inf
        self._last_seen = -math.inf

    def push(self, t: float, mu: np.ndarray, eta: np.ndarray) -> bool:
        """Offers one state; returns True when it became a grid sample.

        Args:
            t: Device time of the state [s] (non-decreasing).
            mu: (4,) CoP relative to both feet [m].
            eta: (6,) CoM relative to both feet [m].

        Raises:
            DataError: Time going backwards, or non-finite values (nothing is stored).
        """
        if not math.isfinite(t) or t < self._last_seen:
            raise DataError(f"sampler time must be finite and non-decreasing, got {t}")
        gap = t - self._last_seen > self.gap_factor * self.dt
        self._last_seen = t
        if gap and self.run:
            self.gaps += 1
            self.run = 0
        if not gap and t + self.tol < self._next_t:
            return False
        if not (np.isfinite(mu).all() and np.isfinite(eta).all()):
            raise DataError("sampler got a non-finite mu/eta; the sample is dropped")
        h, c = self._head, self.capacity
        self._mu[h] = self._mu[h + c] = mu
        self._eta[h] = self._eta[h + c] = eta
        self._head = (h + 1) % c
        self.count += 1
        self.run += 1
        self.last_t = t
        # next grid time: one dt after the previous grid time (no drift), or after t on a restart
        self._next_t = t + self.dt if gap or self.run == 1 else self._next_t + self.dt
        return True

    @property
    def last_seen(self) -> float:
        """Device time of the newest state offered [s]."""
        return self._last_seen

    def ready(self, n: int) -> bool:
        """Whether the last ``n`` samples are on one grid (no gap among them)."""
        return 0 < n <= min(self.run, self.capacity)

    def window(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The newest ``n`` samples (mu (n, 4), eta (n, 6)), oldest first.

        Read-only views into the buffer (no copy): valid until the next :meth:`push`.

        Raises:
            DataError: Fewer than ``n`` samples on the current grid.
        """
        if not self.ready(n):
            raise DataError(
                f"only {min(self.run, self.capacity)} grid samples since the last gap, {n} needed",
                available=min(self.run, self.capacity),
                needed=n,
            )
        end = self._head + self.capacity
        mu, eta = self._mu[end - n : end], self._eta[end - n : end]
        mu.flags.writeable = False
        eta.flags.writeable = False
        return mu, eta
