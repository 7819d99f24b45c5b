"""The client side of the bridge (what the console uses): latest/drained streams, node status
and heartbeats, and commands that wait for the device's acknowledgement.

E-STOP and stop (:meth:`BridgeClient.estop`, :meth:`BridgeClient.stop`, or ``send`` of those
kinds) go out on the device's lane key at Zenoh's REAL_TIME priority and wait on their own lock
and condition: callable from any thread, they never wait behind another command's lock, queue
or acknowledgement."""

from __future__ import annotations

import itertools
import random
import threading
import time
from collections import deque
from dataclasses import dataclass

import zenoh

from bridge import limits
from bridge import schema as s
from bridge.codec import DecodedPlan, MsgpackCodec
from bridge.keys import NODE_CONSOLE, NODE_DEVICE, NODE_PLANNER
from bridge.liveness import HEARTBEAT_TIMEOUT, HeartbeatMonitor, PeerState
from bridge.node_io import NodeIO
from core.errors import BridgeError
from core.types import ExoState, PlanSegment

KNOWN_NODES = frozenset({NODE_DEVICE, NODE_PLANNER, NODE_CONSOLE})
"""Node names whose heartbeat and status the client tracks (others are counted, not kept)."""
LANE_KINDS = frozenset({"estop", "stop"})
"""Commands sent on the lane."""


@dataclass(frozen=True)
class CommandResult:
    """Outcome of one command."""

    id: int
    """Command id [-]."""
    kind: str
    """Command kind."""
    acked: bool
    """Whether the device answered within the timeout."""
    ok: bool
    """Whether the device executed it (False when refused or not acked)."""
    message: str
    """The device's answer, or why there was none."""
    rtt_ms: float
    """Time from sending to the acknowledgement [ms] (the timeout if none)."""


class BridgeClient:
    """Watches one device and its planner and sends commands.

    Args:
        session: An open Zenoh session (the caller owns it).
        device_id: The device to talk to.
        history: How many states/plans :meth:`drain_states`/:meth:`drain_plans` can return.
        peer_timeout: Heartbeat age beyond which a node counts as not alive [s].
    """

    def __init__(
        self,
        session: zenoh.Session,
        device_id: str,
        history: int = 5000,
        peer_timeout: float = HEARTBEAT_TIMEOUT,
    ) -> None:
        self.io = NodeIO.for_node(session, device_id, NODE_CONSOLE)
        self.keys, self.counters, self.boot = self.io.keys, self.io.counters, self.io.boot
        self.codec: MsgpackCodec = self.io.codec
        self._lock = threading.Lock()
        self._states: deque[ExoState] = deque(maxlen=history)
        self._plans: deque[DecodedPlan] = deque(maxlen=history)
        self._state: ExoState | None = None
        self._plan: DecodedPlan | None = None
        self._status: dict[str, s.StatusWire] = {}
        self._peers: dict[str, HeartbeatMonitor] = {}
        self._peer_timeout = peer_timeout
        self._acks: dict[int, s.AckWire] = {}
        self._pending: set[int] = set()
        self._ack_cv = threading.Condition(self._lock)
        self._next_id = random.getrandbits(31) << 16
        # the lane: ids from a disjoint range, its own condition (never self._lock)
        self._lane_ids = itertools.count((1 << 48) + (random.getrandbits(24) << 20))
        self._lane_cv = threading.Condition(threading.Lock())
        self._lane_pending: set[int] = set()
        self._lane_acks: dict[int, s.AckWire] = {}
        io = self.io
        io.publisher("cmd", self.keys.cmd, drop=False)
        io.publisher("lane", self.keys.lane, drop=False, priority=zenoh.Priority.REAL_TIME)
        io.publisher("planner_cmd", self.keys.planner_cmd, drop=False)
        io.subscribe(self.keys.state, "state", self._on_state, limits.STATE)
        io.subscribe(self.keys.plan, "plan", self._on_plan, limits.PLAN)
        io.subscribe(self.keys.ack, "ack", self._on_ack, limits.ACK)
        io.subscribe(self.keys.planner_ack, "ack", self._on_ack, limits.ACK)
        io.subscribe(self.keys.all_status, "status", self._on_status, limits.STATUS)
        io.subscribe(self.keys.all_heartbeats, "heartbeat", self._on_heartbeat, limits.HEARTBEAT)

    # -- callbacks ----------------------------------------------------------------------------
    def _on_state(self, data: bytes) -> None:
        st = self.io.decode("state", self.codec.decode_state, data)
        if st is not None:
            with self._lock:
                self._state = st
                self._states.append(st)

    def _on_plan(self, data: bytes) -> None:
        plan = self.io.decode("plan", self.codec.decode_plan, data)
        if plan is not None:
            with self._lock:
                self._plan = plan
                self._plans.append(plan)

    def _on_ack(self, data: bytes) -> None:
        ack = self.io.decode("ack", self.codec.decode_ack, data)
        if ack is None:
            return
        if ack.id in self._lane_pending:
            with self._lane_cv:
                if ack.id in self._lane_pending:
                    self._lane_acks[ack.id] = ack
                    self._lane_cv.notify_all()
            return
        with self._ack_cv:
            if ack.id in self._pending:
                self._acks[ack.id] = ack
                self._ack_cv.notify_all()

    def _on_status(self, data: bytes) -> None:
        st = self.io.decode("status", self.codec.decode_status, data)
        if st is None:
            return
        if st.node not in KNOWN_NODES:
            self.counters.inc("status_drop_unknown_node")
            return
        with self._lock:
            mon = self._peers.get(st.node)
            if mon is not None and mon.boot and st.boot != mon.boot:
                self.counters.inc("status_drop_other_boot")  # not the process that beats
                return
            self._status[st.node] = st

    def _on_heartbeat(self, data: bytes) -> None:
        hb = self.io.decode("heartbeat", self.codec.decode_heartbeat, data)
        if hb is None:
            return
        if hb.node not in KNOWN_NODES:
            self.counters.inc("heartbeat_drop_unknown_node")
            return
        with self._lock:
            mon = self._peers.setdefault(hb.node, HeartbeatMonitor(self._peer_timeout))
        mon.beat(hb.boot, time.monotonic())

    # -- streams --------------------------------------------------------------------------------
    def latest_state(self) -> ExoState | None:
        """The newest device state (None before the first)."""
        return self._state

    def drain_states(self) -> list[ExoState]:
        """Every state received since the previous call (at most ``history``), oldest first."""
        with self._lock:
            out = list(self._states)
            self._states.clear()
        return out

    def latest_plan(self) -> PlanSegment | None:
        """The newest plan segment seen on the network (None before the first)."""
        plan = self._plan
        return plan.segment if plan is not None else None

    def drain_plans(self) -> list[DecodedPlan]:
        """Every plan received since the previous call, oldest first."""
        with self._lock:
            out = list(self._plans)
            self._plans.clear()
        return out

    def status(self, node: str) -> s.StatusWire | None:
        """The last status of ``node`` ("device", "planner"), None before the first; only the
        process whose heartbeat the client follows is believed (another boot's is dropped)."""
        return self._status.get(node)

    def peer(self, node: str) -> PeerState:
        """Heartbeat state of ``node``."""
        with self._lock:
            mon = self._peers.setdefault(node, HeartbeatMonitor(self._peer_timeout))
        return mon.state(time.monotonic())

    # -- commands -----------------------------------------------------------------------------
    def send(
        self,
        kind: str,
        *,
        value: float = 0.0,
        duration: float = 0.0,
        direction: tuple[float, float, float] = (-1.0, 0.0, 0.0),
        profile: str = "",
        timeout: float = 1.0,
    ) -> CommandResult:
        """Sends a device command and waits up to ``timeout`` [s] for its acknowledgement
        (``estop`` and ``stop`` go on the lane, see :meth:`estop`)."""
        if kind not in s.COMMAND_KINDS:
            raise BridgeError(f"unknown command {kind!r}; use one of {sorted(s.COMMAND_KINDS)}")
        if kind in LANE_KINDS:
            return self._lane_request(kind, timeout)
        cid = self._new_id()
        wire = s.CommandWire(
            v=s.SCHEMA_VERSION,
            device=self.keys.device_id,
            id=cid,
            kind=kind,
            sender=self.boot,
            value=float(value),
            duration=float(duration),
            direction=tuple(float(x) for x in direction),
            profile=profile,
        )
        return self._request("cmd", wire, cid, kind, timeout)

    def estop(self, timeout: float = 1.0) -> CommandResult:
        """E-STOP: sent at once on the device's lane (REAL_TIME priority) and acknowledged
        once latched. Callable from any thread; it takes no lock another command holds and
        waits behind no queue (the device latches ESTOP on arrival, before its next tick).

        Args:
            timeout: How long to wait for the acknowledgement [s] (the e-stop is sent either
                way; ``acked`` False says none came).
        """
        return self._lane_request("estop", timeout)

    def stop(self, timeout: float = 1.0) -> CommandResult:
        """Controlled stop on the lane, like :meth:`estop` but latching nothing."""
        return self._lane_request("stop", timeout)

    def _lane_request(self, kind: str, timeout: float) -> CommandResult:
        cid = next(self._lane_ids)
        wire = s.CommandWire(
            v=s.SCHEMA_VERSION, device=self.keys.device_id, id=cid, kind=kind, sender=self.boot
        )
        payload = self.codec.dumps(wire)
        with self._lane_cv:
            self._lane_pending.add(cid)
        t0 = time.perf_counter()
        self.io.put("lane", payload)
        deadline = time.monotonic() + timeout
        with self._lane_cv:
            while cid not in self._lane_acks:
                left = deadline - time.monotonic()
                if left <= 0:
                    self._lane_pending.discard(cid)
                    self.counters.inc("cmd_timeout")
                    msg = f"no acknowledgement within {timeout:g} s"
                    return CommandResult(cid, kind, False, False, msg, timeout * 1e3)
                self._lane_cv.wait(left)
            ack = self._lane_acks.pop(cid)
            self._lane_pending.discard(cid)
        rtt = (time.perf_counter() - t0) * 1e3
        return CommandResult(cid, kind, True, ack.ok, ack.message, rtt)

    def configure_planner(
        self, kind: str, timeout: float = 2.0, blob: bytes = b"", **args: s.ConfigValue
    ) -> CommandResult:
        """Sends a planner setting (the console's planner takes ``apply``, see
        :func:`bridge.planner_host.parse_apply`; ``blob``: content it carries, e.g. a G
        snapshot's bytes) and waits for the planner's acknowledgement; it applies between
        planning cycles."""
        cid = self._new_id()
        wire = s.PlannerCommandWire(
            v=s.SCHEMA_VERSION,
            device=self.keys.device_id,
            id=cid,
            kind=kind,
            args=args,
            sender=self.boot,
            blob=blob,
        )
        return self._request("planner_cmd", wire, cid, kind, timeout)

    def _new_id(self) -> int:
        with self._lock:
            self._next_id += 1
            self._pending.add(self._next_id)
            return self._next_id

    def _request(self, pub: str, wire, cid: int, kind: str, timeout: float) -> CommandResult:
        t0 = time.perf_counter()
        self.io.put(pub, self.codec.dumps(wire))
        deadline = time.monotonic() + timeout
        with self._ack_cv:
            while cid not in self._acks:
                left = deadline - time.monotonic()
                if left <= 0:
                    self._pending.discard(cid)
                    self.counters.inc("cmd_timeout")
                    return CommandResult(
                        cid,
                        kind,
                        False,
                        False,
                        f"no acknowledgement within {timeout:g} s",
                        timeout * 1e3,
                    )
                self._ack_cv.wait(left)
            ack = self._acks.pop(cid)
            self._pending.discard(cid)
        rtt = (time.perf_counter() - t0) * 1e3
        return CommandResult(cid, kind, True, ack.ok, ack.message, rtt)

    def close(self) -> None:
        """Undeclares the client's subscribers and publishers (the session stays open)."""
        self.io.close()
