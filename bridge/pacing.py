"""Pacing a control loop to the wall clock (a speed factor, bounded catch-up)."""

from __future__ import annotations

import time

from core.errors import ConfigError


class Pacer:
    """Sleeps so that tick k ends at ``t_start + k * dt / speed`` of wall time.

    A loop that falls behind by more than ``max_lag`` does not race to catch up: the schedule
    restarts from now (a *resync*), so device time then runs slower than the wall clock.

    Args:
        dt: Device time per tick [s].
        speed: Device seconds per wall second; ``inf`` never sleeps [-].
        max_lag: Largest lag made up by running ticks back to back [s].
    """

    def __init__(self, dt: float, speed: float = 1.0, max_lag: float = 0.05) -> None:
        if not (dt > 0 and speed > 0 and max_lag > 0):
            raise ConfigError(f"Pacer needs dt, speed, max_lag > 0 (got {dt}, {speed}, {max_lag})")
        self.period = dt / speed
        self.max_lag = max_lag
        self._t0 = time.perf_counter()
        self._k = 0

    def wait_next(self) -> bool:
        """Ends the current tick: sleeps until the next is due. Returns True on a resync."""
        self._k += 1
        if self.period == 0.0:  # speed inf: unpaced
            return False
        ahead = self._t0 + self._k * self.period - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
            return False
        if -ahead > self.max_lag:
            self._t0 -= ahead
            return True
        return False
