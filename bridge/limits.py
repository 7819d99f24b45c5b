"""What a node takes from the wire per stream: a size limit and rate limits (token buckets).

Every subscriber of a node checks a sample's size before copying or decoding it and takes a
token from the stream's bucket (all senders together), so a flood costs a bounded amount of
CPU and memory; a decoded message then takes a token from its sender's bucket (boot id or
command sender, at most :data:`SENDERS` of them), so one noisy sender cannot use the whole
stream's budget. Pure bookkeeping on a monotonic clock: no sockets here.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from bridge import schema as s
from bridge.seqwatch import SenderTable
from core.errors import ConfigError

SENDERS = 32
"""Senders tracked per stream (least recently seen forgotten first) [-]."""

MAX_MESSAGE_BYTES = 1 << 20
"""Largest message any stream accepts, the largest plan included [bytes]: the bridge's value
for Zenoh's ``transport/link/rx/max_message_size`` (default 1 GiB, set by
:func:`bridge.session.build_config`), so that a huge message is refused by the transport before
it is reassembled in memory (loosely in Zenoh 1.10, see :mod:`bridge.session`; the per-stream
limits below act after)."""


@dataclass(frozen=True)
class StreamLimit:
    """Limits of one incoming stream."""

    max_bytes: int
    """Largest accepted message [bytes]; a bigger one is dropped unread (``oversize``)."""
    rate: float
    """Messages per second the stream accepts from all senders together [1/s]."""
    burst: float
    """Messages accepted at once above the rate [-]."""
    sender_rate: float = 0.0
    """Messages per second accepted from one sender [1/s]; 0: no per-sender limit."""
    sender_burst: float = 0.0
    """Messages accepted at once from one sender above its rate [-]."""

    def __post_init__(self) -> None:
        if self.max_bytes < 1 or not (self.rate > 0 and self.burst >= 1):
            raise ConfigError(
                f"stream limit needs max_bytes >= 1, rate > 0 and burst >= 1, got {self}"
            )
        if self.sender_rate < 0 or (self.sender_rate > 0 and self.sender_burst < 1):
            raise ConfigError(f"per-sender rate needs a burst >= 1, got {self}")


class TokenBucket:
    """``rate`` tokens per second up to ``burst``; :meth:`take` spends one (thread-safe).

    Args:
        rate: Refill rate [1/s].
        burst: Capacity [-].
        clock: Monotonic clock [s] (tests pass their own).
    """

    def __init__(self, rate: float, burst: float, clock=time.monotonic) -> None:
        self.rate, self.burst, self._clock = rate, burst, clock
        self._tokens = burst
        self._t = clock()
        self._lock = threading.Lock()

    def take(self) -> bool:
        """Spends one token; False (and nothing spent) when empty."""
        with self._lock:
            now = self._clock()
            self._tokens = min(self.burst, self._tokens + (now - self._t) * self.rate)
            self._t = now
            if self._tokens >= 1.0:
                self._tokens -= 1.0
                return True
            return False


class SenderLimiter:
    """Per-sender token buckets in a bounded table (see :class:`SenderTable`).

    Args:
        rate: Messages per second per sender [1/s].
        burst: Burst per sender [-].
    """

    def __init__(self, rate: float, burst: float, clock=time.monotonic) -> None:
        self._table: SenderTable[TokenBucket] = SenderTable(
            SENDERS, lambda: TokenBucket(rate, burst, clock)
        )

    def take(self, sender: str) -> bool:
        """Spends one of ``sender``'s tokens; False when it is over its rate."""
        return self._table.get(sender).take()

    def __len__(self) -> int:
        return len(self._table)


_STATE_BYTES = 1024
_PLAN_BYTES = 1024 + 8 * (6 + 4) * s.MAX_PLAN_POINTS

STATE = StreamLimit(max_bytes=_STATE_BYTES, rate=5000.0, burst=2000.0)
"""Device states (1 kHz in real time; up to 5x for a sped-up simulation)."""
PLAN = StreamLimit(
    max_bytes=_PLAN_BYTES, rate=5000.0, burst=1000.0, sender_rate=400.0, sender_burst=100.0
)
"""Plan segments (100 Hz from the planner): the stream's rate bounds the decoding work of a
flood (about 20 us a plan), one boot's rate keeps a forger's plans from crowding the queue."""
COMMAND = StreamLimit(
    max_bytes=2048, rate=5000.0, burst=1000.0, sender_rate=50.0, sender_burst=50.0
)
"""Operator commands (a few per second from a person; scripts burst): the stream's rate bounds
the decoding work, the sender's rate refuses a flooding sender and leaves room for others."""
LANE = StreamLimit(max_bytes=2048, rate=1e6, burst=1e6)
"""The E-STOP/stop lane: never rate-limited (only its size is checked)."""
PLANNER_COMMAND = StreamLimit(
    max_bytes=MAX_MESSAGE_BYTES, rate=500.0, burst=100.0, sender_rate=20.0, sender_burst=20.0
)
"""Planner settings: the console's whole planner description is a few kB, plus the G snapshot
it carries by content (173 kB at the paper's T_ini = 10, N = 20; a G whose file exceeds
:data:`MAX_MESSAGE_BYTES` is refused by the console before sending)."""
HEARTBEAT = StreamLimit(max_bytes=1024, rate=5000.0, burst=1000.0)
"""Heartbeats (50 Hz per node; another boot's are ignored while the live one beats, see
:class:`bridge.liveness.HeartbeatMonitor`)."""
STATUS = StreamLimit(max_bytes=65536, rate=1000.0, burst=200.0)
"""Status messages (5 Hz per node, counters included)."""
ACK = StreamLimit(max_bytes=4096, rate=5000.0, burst=1000.0)
"""Acknowledgements (one per command)."""
