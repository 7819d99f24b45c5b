"""Accounting of a numbered stream at its receiver and of slow publishes at its sender.

The receiver side (:class:`SeqWatch`) tells real loss (a sequence number skipped and never seen
later) from reordering and duplicates, and keeps the first missing numbers so that a benchmark
can match them against the sender's record of publishes that waited on a full transmit queue
(:class:`SlowPuts`). Pure bookkeeping: no sockets here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from core.errors import ConfigError

KEEP = 256
"""Missing sequence numbers a receiver keeps for its report [-]."""

RESTART_BELOW = 1000
"""A number this far below the highest seen means the sender restarted (its counter began
again): the accounting starts over instead of calling every later message a duplicate [-]."""

KEEP_SLOW = 20_000
"""Slow-put sequence numbers a sender keeps for its report (enough for a 10 s benchmark run
at 1 kHz where every put is slow) [-]."""


@dataclass(frozen=True)
class SeqReport:
    """What one receiver saw of a numbered stream."""

    received: int
    """Messages received, duplicates included [-]."""
    first: int
    """First sequence number received (-1: none) [-]."""
    last: int
    """Highest sequence number received (-1: none) [-]."""
    missing: int
    """Numbers between first and last never received (the loss) [-]."""
    late: int
    """Messages that arrived after a higher number (reordered; not loss) [-]."""
    duplicates: int
    """Messages whose number had been received already [-]."""
    restarts: int
    """Times the sender's numbering began again (see :data:`RESTART_BELOW`); first, last,
    missing and late then describe the numbering since the last restart [-]."""
    missing_seqs: tuple[int, ...]
    """The first :data:`KEEP` missing numbers, ascending [-]."""

    def as_dict(self) -> dict:
        """Plain-JSON form (for node reports)."""
        return {
            "received": self.received,
            "first": self.first,
            "last": self.last,
            "missing": self.missing,
            "late": self.late,
            "duplicates": self.duplicates,
            "restarts": self.restarts,
            "missing_seqs": list(self.missing_seqs),
        }


class SeqWatch:
    """Tracks the sequence numbers of one sender (call :meth:`see` from any one thread).

    A number above ``last + 1`` opens a hole; a late arrival fills it again, so
    :attr:`missing` counts only numbers that never came. A number more than
    :data:`RESTART_BELOW` below the highest seen starts the accounting over (a restarted
    sender), counted in :attr:`restarts`.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.received = 0
        self.first = -1
        self.last = -1
        self.late = 0
        self.duplicates = 0
        self.restarts = 0
        self._holes: set[int] = set()

    def see(self, seq: int) -> int:
        """Records number ``seq``; returns how many new holes it opened (0 in order)."""
        with self._lock:
            self.received += 1
            if 0 <= seq < self.last - RESTART_BELOW:
                self.restarts += 1
                self.last = -1
                self._holes.clear()
            if self.last < 0:
                self.first = self.last = seq
                return 0
            if seq > self.last:
                opened = seq - self.last - 1
                self._holes.update(range(self.last + 1, seq))
                self.last = seq
                return opened
            if seq in self._holes:
                self._holes.discard(seq)
                self.late += 1
            else:
                self.duplicates += 1
            return 0

    @property
    def missing(self) -> int:
        """Numbers skipped and not (yet) received [-]."""
        return len(self._holes)

    def report(self) -> SeqReport:
        """A snapshot."""
        with self._lock:
            return SeqReport(
                received=self.received,
                first=self.first,
                last=self.last,
                missing=len(self._holes),
                late=self.late,
                duplicates=self.duplicates,
                restarts=self.restarts,
                missing_seqs=tuple(sorted(self._holes)[:KEEP]),
            )


class SlowPuts:
    """Sender-side record of publishes that took at least ``threshold`` [s].

    A DROP publisher whose transmit queue stays full waits ``wait_before_drop`` and then
    discards the sample, so a put that took that long most likely lost its sample; the seqs
    recorded here are matched against a receiver's :attr:`SeqReport.missing_seqs`.

    Args:
        threshold: Put duration counted as slow [s].
    """

    def __init__(self, threshold: float) -> None:
        if not threshold > 0:
            raise ConfigError(f"slow-put threshold must be > 0 s, got {threshold}")
        self.threshold = threshold
        self.count = 0
        self.max_s = 0.0
        self.seqs: list[int] = []

    def record(self, seq: int, took: float) -> None:
        """Notes one publish of number ``seq`` that took ``took`` [s]."""
        if took > self.max_s:
            self.max_s = took
        if took >= self.threshold:
            self.count += 1
            if len(self.seqs) < KEEP_SLOW:
                self.seqs.append(seq)

    def as_dict(self) -> dict:
        """Plain-JSON form (for node reports)."""
        return {
            "threshold_ms": self.threshold * 1e3,
            "count": self.count,
            "max_ms": self.max_s * 1e3,
            "seqs": list(self.seqs),
        }
