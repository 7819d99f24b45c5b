"""Counters, boot ids and the application heartbeat monitor shared by the nodes.

Zenoh's own session lease is 10 s, far too slow for control; nodes therefore publish a small
heartbeat every ``HEARTBEAT_PERIOD`` and peers declare them lost after a timeout measured on
their own monotonic clock. Pure logic: no sockets here.
"""

from __future__ import annotations

import threading
import uuid
from collections import defaultdict
from dataclasses import dataclass

HEARTBEAT_PERIOD = 0.02
"""Default heartbeat period [s]."""

HEARTBEAT_TIMEOUT = 0.1
"""Default time without heartbeat after which a peer is lost [s]."""


def new_boot_id() -> str:
    """A random id for this process start (a restarted node gets a new one)."""
    return uuid.uuid4().hex[:12]


class Counters:
    """Thread-safe named event counters (received, dropped by reason, rejected...)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._c: defaultdict[str, int] = defaultdict(int)

    def inc(self, name: str, n: int = 1) -> None:
        """Adds ``n`` to counter ``name``."""
        with self._lock:
            self._c[name] += n

    def get(self, name: str) -> int:
        """Current value of ``name`` (0 if never counted)."""
        with self._lock:
            return self._c.get(name, 0)

    def snapshot(self) -> dict[str, int]:
        """A copy of all counters."""
        with self._lock:
            return dict(self._c)


@dataclass(frozen=True)
class PeerState:
    """What the monitor knows about a peer at one instant."""

    seen: bool
    """Whether any heartbeat was ever received [-]."""
    alive: bool
    """Seen and the last heartbeat is within the timeout [-]."""
    age: float
    """Time since the last heartbeat [s] (inf if never seen)."""
    boot: str
    """Boot id of the last heartbeat ("" if never seen)."""
    restarted: bool
    """The boot id changed since the previous heartbeat (latched until :meth:`clear`)."""
    lapsed: bool = False
    """Two heartbeats of the same process arrived further apart than the timeout, whether or
    not anyone looked at the state in between (latched until :meth:`clear`)."""


class HeartbeatMonitor:
    """Tracks the heartbeats of one peer node against a timeout.

    The peer is one process (boot id) at a time: while it beats, heartbeats from any other
    boot are ignored (:meth:`beat` returns False), so a forged or second process cannot make
    a live planner look restarted. Once the live one has been silent past the timeout (lost),
    the next boot heard takes over and counts as a restart. Gaps are judged on arrival times:
    a heartbeat that comes more than the timeout after the previous one of its process marks
    the peer *lapsed*, so a loss that a starved reader never saw (it looked before the gap
    and after the next beat) is still caught.

    Args:
        timeout: Time without heartbeat after which the peer counts as lost [s].
    """

    def __init__(self, timeout: float = HEARTBEAT_TIMEOUT) -> None:
        if not timeout > 0:
            from core.errors import ConfigError

            raise ConfigError(f"heartbeat timeout must be > 0 s, got {timeout}")
        self.timeout = timeout
        self._lock = threading.Lock()
        self._last = -1.0
        self._boot = ""
        self._restarted = False
        self._lapsed = False
        self.last_gap = 0.0
        """Interval between the last two heartbeats of the same process [s]."""
        self.max_gap = 0.0
        """Largest interval between two heartbeats of the same process so far [s]."""
        self.other_boots = 0
        """Heartbeats ignored because another process was live [-]."""

    def beat(self, boot: str, now: float) -> bool:
        """Records a heartbeat from process ``boot`` at monotonic time ``now`` [s]; False when
        it was ignored (another process is live)."""
        return self.take(boot, now) != "ignored"

    def take(self, boot: str, now: float) -> str:
        """Like :meth:`beat`, saying what the heartbeat did: "ignored" (another process is
        live), "takeover" (``boot`` replaces a process silent past the timeout: that one was
        lost, whether or not anyone has looked at :meth:`state` meanwhile), "lapsed" (the same
        process, after a gap longer than the timeout: it was lost meanwhile) or "live"."""
        with self._lock:
            took_over = bool(self._boot) and boot != self._boot
            lapsed = False
            if took_over:
                if now - self._last <= self.timeout:
                    self.other_boots += 1
                    return "ignored"
                self._restarted = True
            elif self._last >= 0.0:
                self.last_gap = now - self._last
                self.max_gap = max(self.max_gap, self.last_gap)
                lapsed = self.last_gap > self.timeout
                self._lapsed |= lapsed
            self._boot = boot
            self._last = now
            return "takeover" if took_over else "lapsed" if lapsed else "live"

    @property
    def boot(self) -> str:
        """Boot id of the live (or last heard) process ("" if none)."""
        return self._boot

    def state(self, now: float) -> PeerState:
        """The peer's state at monotonic time ``now`` [s]."""
        with self._lock:
            seen = self._last >= 0.0
            age = now - self._last if seen else float("inf")
            alive = seen and age <= self.timeout
            return PeerState(seen, alive, age, self._boot, self._restarted, self._lapsed)

    def clear(self) -> None:
        """Forgets the restart and lapse flags (after an operator reset)."""
        with self._lock:
            self._restarted = False
            self._lapsed = False
