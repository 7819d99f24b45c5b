"""Low-passed finite-difference rate of a vector signal (the controller's ``qdd_d``)."""

from __future__ import annotations

import numpy as np

from core.errors import ConfigError


class DifferencedRate:
    """``rate += a ((x - x_prev) / dt - rate)`` with ``a = dt / (time_constant + dt)``.

    A first-order low-pass of the backward difference, computed in place (no allocation per
    update).

    Args:
        n: Length of the signal [-].
        dt: Sampling period [s] (> 0).
        time_constant: Low-pass time constant [s] (>= 0; 0 gives the plain difference).

    Raises:
        ConfigError: ``dt`` is not positive or ``time_constant`` is negative.
    """

    def __init__(self, n: int, dt: float, time_constant: float) -> None:
        if not dt > 0 or not time_constant >= 0:
            raise ConfigError(f"DifferencedRate needs dt > 0 and time_constant >= 0, got "
                              f"dt={dt}, time_constant={time_constant}")
        self.prev = np.zeros(n)
        """The last sample (what the next difference starts from)."""
        self.rate = np.zeros(n)
        """The filtered rate [signal unit / s]."""
        self._inv_dt = 1.0 / dt
        self._gain = dt / (time_constant + dt)
        self._d = np.zeros(n)

    def restart(self, x: np.ndarray) -> None:
        """Differences start again from ``x``, with a zero rate."""
        self.prev[:] = x
        self.rate[:] = 0.0

    def update(self, x: np.ndarray) -> np.ndarray:
        """Adds sample ``x``; returns :attr:`rate` (the filter's own buffer)."""
        d = np.subtract(x, self.prev, out=self._d)
        d *= self._inv_dt
        d -= self.rate
        d *= self._gain
        self.rate += d
        self.prev[:] = x
        return self.rate
