"""What the device's control loop measures about itself: the work time of each tick and the
ticks that overran the period, how long each state publish took (the slow ones by sequence
number, see :class:`bridge.seqwatch.SlowPuts`) and, for the benchmark, every sample plus the
state-to-plan round trips. Pure bookkeeping: no sockets here."""

from __future__ import annotations

from collections import deque

from bridge.seqwatch import SlowPuts

SLOW_PUT = 0.0005
"""A state publish taking this long waited on a full transmit queue (Zenoh's default
``wait_before_drop`` is 1 ms, after which a DROP publisher discards the sample) [s]."""

SAMPLES = 200_000
"""Per-tick samples kept when recording (about 3 minutes at 1 kHz) [-]."""


class LoopStats:
    """Measurements of one device loop.

    Args:
        record: Also keep every tick/put sample and the round trips (benchmark) [-].
    """

    def __init__(self, record: bool = False) -> None:
        self.record = record
        self.tick_max = 0.0
        """Longest tick work so far [s]."""
        self.tick_overruns = 0
        """Ticks whose work (commands, plans, backend, publish) took longer than a period."""
        self.slow_puts = SlowPuts(SLOW_PUT)
        """State publishes that waited on a full transmit queue (likely dropped)."""
        self.tick_ms: deque[float] = deque(maxlen=SAMPLES)
        """Work time of each tick [ms] (when recording)."""
        self.put_ms: deque[float] = deque(maxlen=SAMPLES)
        """Duration of each state publish [ms] (when recording)."""
        self.round_trips_ms: deque[float] = deque(maxlen=SAMPLES)
        """Wall time from publishing a state to receiving the plan stamped with it [ms]."""
        self._pub_wall: dict[float, float] = {}

    def tick(self, took: float, period: float) -> None:
        """One tick's work took ``took`` [s] of a ``period`` [s] (0: unpaced, no overruns)."""
        if took > self.tick_max:
            self.tick_max = took
        if 0.0 < period < took:
            self.tick_overruns += 1
        if self.record:
            self.tick_ms.append(took * 1e3)

    def state_put(self, seq: int, t: float, wall: float, took: float) -> None:
        """State ``seq`` of device time ``t`` [s] was published at ``wall`` [s, perf_counter]
        by a put that took ``took`` [s]."""
        self.slow_puts.record(seq, took)
        if self.record:
            self.put_ms.append(took * 1e3)
            self._pub_wall[t] = wall
            if len(self._pub_wall) > 4096:
                del self._pub_wall[next(iter(self._pub_wall))]

    def plan_arrived(self, stamp: float, wall: float) -> None:
        """A plan stamped ``stamp`` [s, device time] arrived at ``wall`` [s, perf_counter]."""
        if self.record:
            sent = self._pub_wall.get(stamp)
            if sent is not None:
                self.round_trips_ms.append((wall - sent) * 1e3)
