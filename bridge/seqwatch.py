"""Accounting of a numbered stream at its receiver and of slow publishes at its sender.

The receiver side (:class:`SeqWatch`) tells real loss (a sequence number skipped and never seen
later) from reordering and duplicates in O(1) memory per sender: gaps are counted, never
enumerated, and only the last :data:`WINDOW` numbers are told apart exactly (a bit mask), so a
forged number 3e9 ahead costs one subtraction, not 3e9 set entries. The first :data:`KEEP`
missing numbers are kept so that a benchmark can match them against the sender's record of
publishes that waited on a full transmit queue (:class:`SlowPuts`). :class:`SenderTable` holds
one watch per sender id in a bounded table. Pure bookkeeping: no sockets here.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Generic, TypeVar

from core.errors import ConfigError

KEEP = 256
"""Missing sequence numbers a receiver keeps for its report (the first ones skipped) [-]."""

WINDOW = 4096
"""Numbers below the highest seen that are still told apart as late or duplicate [-]; an
older number is counted as ``untracked`` (late or duplicate, no longer known which)."""

RESTART_BELOW = 1000
"""A number this far below the highest seen means the sender restarted (its counter began
again): the accounting starts over instead of calling every later message a duplicate [-]."""

KEEP_SLOW = 20_000
"""Slow-put sequence numbers a sender keeps for its report (enough for a 10 s benchmark run
at 1 kHz where every put is slow) [-]."""

_MASK = (1 << (WINDOW + 1)) - 1
"""Bits 1..WINDOW of the hole mask (bit k: number ``last - k`` is missing)."""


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
    """Of the first :data:`KEEP` numbers skipped, those still missing, ascending [-]."""
    untracked: int = 0
    """Messages more than :data:`WINDOW` below the highest number that were not among the
    kept missing numbers: late or duplicate, no longer told apart (still counted missing) [-]."""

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
            "untracked": self.untracked,
            "missing_seqs": list(self.missing_seqs),
        }


class SeqWatch:
    """Tracks the sequence numbers of one sender (call :meth:`see` from any one thread).

    A number above ``last + 1`` opens a gap of ``seq - last - 1`` (counted, not listed); a late
    arrival within the last :data:`WINDOW` numbers fills its hole again, so :attr:`missing`
    counts only numbers that never came. A number more than :data:`RESTART_BELOW` below the
    highest seen starts the accounting over (a restarted sender), counted in :attr:`restarts`.
    Memory is constant whatever the numbers: a :data:`WINDOW`-bit mask and at most
    :data:`KEEP` kept numbers.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.received = 0
        self.first = -1
        self.last = -1
        self.late = 0
        self.duplicates = 0
        self.restarts = 0
        self.untracked = 0
        self.missing = 0
        """Numbers skipped and not (yet) received [-]."""
        self._mask = 0
        self._first_holes: set[int] = set()
        self._kept = 0  # numbers ever put into _first_holes since the last (re)start

    def see(self, seq: int) -> int:
        """Records number ``seq``; returns how many new holes it opened (0 in order)."""
        with self._lock:
            self.received += 1
            if 0 <= seq < self.last - RESTART_BELOW:
                self.restarts += 1
                self.last = -1
            if self.last < 0:
                self.first = self.last = seq
                self.missing = self._mask = self._kept = 0
                self._first_holes.clear()
                return 0
            if seq > self.last:
                return self._advance(seq)
            self._fill(seq)
            return 0

    def _advance(self, seq: int) -> int:
        gap = seq - self.last - 1
        if gap:
            self._keep(self.last + 1, gap)
            self.missing += gap
        if gap >= WINDOW:
            self._mask = _MASK & ~1  # every tracked number below seq is a hole
        elif self._mask or gap:
            self._mask = ((self._mask << (gap + 1)) | (((1 << gap) - 1) << 1)) & _MASK
        self.last = seq
        return gap

    def _keep(self, start: int, gap: int) -> None:
        room = KEEP - self._kept
        if room > 0:
            n = min(room, gap)
            self._first_holes.update(range(start, start + n))
            self._kept += n

    def _fill(self, seq: int) -> None:
        k = self.last - seq
        bit = 1 << k if 0 < k <= WINDOW else 0
        if seq in self._first_holes or self._mask & bit:
            self._first_holes.discard(seq)
            self._mask &= ~bit
            self.missing -= 1
            self.late += 1
        elif bit or k == 0:
            self.duplicates += 1
        else:
            self.untracked += 1

    def report(self) -> SeqReport:
        """A snapshot."""
        with self._lock:
            return SeqReport(
                received=self.received,
                first=self.first,
                last=self.last,
                missing=self.missing,
                late=self.late,
                duplicates=self.duplicates,
                restarts=self.restarts,
                missing_seqs=tuple(sorted(self._first_holes)),
                untracked=self.untracked,
            )


W = TypeVar("W")


class SenderTable(Generic[W]):
    """One record per sender id, at most ``capacity`` of them (least recently seen evicted).

    Forged sender ids (boot ids, command senders) cannot grow a node's memory: the table
    keeps the ``capacity`` most recently seen and counts the evictions.

    Args:
        capacity: Most senders kept [-].
        factory: Makes the record of a new sender.
    """

    def __init__(self, capacity: int, factory: Callable[[], W]) -> None:
        if capacity < 1:
            raise ConfigError(f"sender table capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._factory = factory
        self._items: OrderedDict[str, W] = OrderedDict()
        self._lock = threading.Lock()
        self.evicted = 0
        """Senders dropped to make room [-]."""

    def get(self, sender: str) -> W:
        """The record of ``sender`` (created, evicting the stalest one if full)."""
        with self._lock:
            item = self._items.get(sender)
            if item is None:
                if len(self._items) >= self.capacity:
                    self._items.popitem(last=False)
                    self.evicted += 1
                item = self._items[sender] = self._factory()
            else:
                self._items.move_to_end(sender)
            return item

    def items(self) -> list[tuple[str, W]]:
        """A snapshot of (sender, record), stalest first."""
        with self._lock:
            return list(self._items.items())

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter([k for k, _ in self.items()])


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
