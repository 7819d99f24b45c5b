"""Where the device node's commands wait for the control loop: two lanes.

* The **lane** takes ``estop`` and ``stop`` (from their own key, :attr:`DeviceKeys.lane`, or
  the command key): never rate-limited, never queued behind other commands, never dropped. An
  ``estop`` latches :attr:`core.types.Fault.ESTOP` on arrival (plans and ``start`` are refused
  from that instant) and is acknowledged at once at REAL_TIME priority; the loop commands the
  backend's controlled stop first thing at its next tick (once, however many arrived). A
  ``stop`` runs at that tick too and is acknowledged with the backend's answer; beyond
  :data:`LANE_MAX` waiting stops (a flood) a new one is acknowledged at once as coalesced
  with the waiting ones, which are idempotent.
* The **queue** takes every other command, at most ``queue_max`` waiting, at most a quarter of
  them from one sender, and at most the sender's rate (:data:`bridge.limits.COMMAND`); a
  command that does not fit is refused with the reason at once (``ok=false``), never silently
  dropped. So a flooding sender cannot fill the queue: another sender's command (the
  operator's ``start``) still finds room. Refusals are themselves acknowledged at most
  :data:`REFUSALS_PER_SENDER` times a second per sender and :data:`REFUSALS_PER_S` in all (a
  flood is counted, not answered; a sender that is rarely refused always hears why).

No control math and no device state here: the loop executes what it takes out.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable

import zenoh

from bridge import schema as s
from bridge.limits import COMMAND, SenderLimiter, TokenBucket
from bridge.liveness import Counters
from bridge.node_io import NodeIO
from core.types import Fault

LANE_KINDS = frozenset({"estop", "stop"})
"""Commands that travel on the lane."""
LANE_MAX = 1024
"""Lane commands waiting for the loop beyond which new ones are acknowledged as coalesced [-]."""
REFUSALS_PER_S = 500.0
"""Refusal acknowledgements sent per second at most, all senders together (beyond: counted
only) [1/s]."""
REFUSALS_PER_SENDER = 5.0
"""Refusal acknowledgements sent per second to one sender at most [1/s]."""


class CommandIntake:
    """The lane and the bounded queue of one device node (offer from any thread).

    Args:
        io: The node's I/O (publishers ``ack``, ``ack_lane`` and ``ack_refuse`` declared here).
        counters: Where ``cmd_*`` intake counts go.
        latch: Latches fault bits on the node (thread-safe).
        queue_max: Other commands waiting at most [-].
    """

    def __init__(
        self, io: NodeIO, counters: Counters, latch: Callable[[int], None], queue_max: int
    ) -> None:
        self.io, self.counters, self._latch = io, counters, latch
        self.queue_max = queue_max
        self._lane: deque[s.CommandWire] = deque()
        self._estop: s.CommandWire | None = None
        self._queue: deque[s.CommandWire] = deque()
        self._lock = threading.Lock()
        self.per_sender = max(1, queue_max // 4)
        """Commands waiting from one sender at most [-]."""
        self._waiting: dict[str, int] = {}
        self._senders = SenderLimiter(COMMAND.sender_rate, COMMAND.sender_burst)
        self._refusals = TokenBucket(REFUSALS_PER_S, REFUSALS_PER_S)
        self._sender_refusals = SenderLimiter(REFUSALS_PER_SENDER, REFUSALS_PER_SENDER)
        io.publisher("ack_lane", io.keys.ack, drop=False, priority=zenoh.Priority.REAL_TIME)
        io.publisher("ack_refuse", io.keys.ack, drop=True)

    def offer(self, cmd: s.CommandWire, limited: bool = True) -> None:
        """Takes one decoded command (``limited``: apply the sender's rate limit)."""
        if cmd.kind in LANE_KINDS:
            self._offer_lane(cmd)
            return
        if limited and not self._senders.take(cmd.sender):
            self.refuse(
                cmd,
                "rate",
                f"more than {COMMAND.sender_rate:g} commands/s from "
                f"sender {cmd.sender!r}: slow down and send it again",
            )
            return
        with self._lock:
            full = len(self._queue) >= self.queue_max
            mine = self._waiting.get(cmd.sender, 0) >= self.per_sender
            if not (full or mine):
                self._queue.append(cmd)
                self._waiting[cmd.sender] = self._waiting.get(cmd.sender, 0) + 1
        if mine and not full:
            self.refuse(
                cmd,
                "sender_queue",
                f"{self.per_sender} commands from sender {cmd.sender!r} already wait: send "
                "it again once they ran (estop and stop are never queued)",
            )
        elif full:
            self.refuse(
                cmd,
                "queue_full",
                f"device command queue full ({self.queue_max} "
                "waiting): send it again later (estop and stop are never queued)",
            )

    def _offer_lane(self, cmd: s.CommandWire) -> None:
        if cmd.kind == "estop":
            self._latch(Fault.ESTOP)  # refuses plans and start from now on, whatever the loop does
            with self._lock:
                if self._estop is None:
                    self._estop = cmd
            self.io.ack(cmd.id, True, "estop latched", "ack_lane")
            return
        with self._lock:
            room = len(self._lane) < LANE_MAX
            if room:
                self._lane.append(cmd)
        if not room:
            self.counters.inc("cmd_lane_coalesced")
            self.io.ack(cmd.id, True, "stop coalesced with the waiting stops", "ack_lane")

    def refuse(self, cmd: s.CommandWire, reason: str, message: str) -> None:
        """Refuses ``cmd`` now (counted ``cmd_refused_<reason>``; acked within the limit)."""
        self.counters.inc(f"cmd_refused_{reason}")
        if self._sender_refusals.take(cmd.sender) and self._refusals.take():
            self.io.ack(cmd.id, False, message, "ack_refuse")
        else:
            self.counters.inc("cmd_refused_unacked")

    def take_lane(self) -> tuple[s.CommandWire | None, list[s.CommandWire]]:
        """The first e-stop that arrived since the last call (None if none; already
        acknowledged) and every waiting stop, oldest first: the loop runs them before anything."""
        with self._lock:
            estop, self._estop = self._estop, None
            stops = list(self._lane)
            self._lane.clear()
        return estop, stops

    def take(self, n: int) -> list[s.CommandWire]:
        """Up to ``n`` waiting queued commands, oldest first."""
        with self._lock:
            k = min(n, len(self._queue))
            out = [self._queue.popleft() for _ in range(k)]
            for c in out:
                left = self._waiting[c.sender] - 1
                if left:
                    self._waiting[c.sender] = left
                else:
                    del self._waiting[c.sender]
            return out

    @property
    def waiting(self) -> int:
        """Commands waiting in both lanes [-]."""
        return len(self._lane) + len(self._queue) + (self._estop is not None)
