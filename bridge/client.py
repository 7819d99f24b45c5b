"""The client side of the bridge (what the console uses): latest/drained streams, node status
and heartbeats, and commands that wait for the device's acknowledgement."""

from __future__ import annotations

import random
import threading
import time
from collections import deque
from dataclasses import dataclass

import zenoh

from bridge import schema as s
from bridge.codec import DecodedPlan, MsgpackCodec
from bridge.keys import NODE_CONSOLE
from bridge.liveness import HEARTBEAT_TIMEOUT, HeartbeatMonitor, PeerState
from bridge.node_io import NodeIO
from core.errors import BridgeError
from core.types import ExoState, PlanSegment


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
        self.io.publisher("cmd", self.keys.cmd, drop=False)
        self.io.subscribe(self.keys.state, self._on_state)
        self.io.subscribe(self.keys.plan, self._on_plan)
        self.io.publisher("planner_cmd", self.keys.planner_cmd, drop=False)
        self.io.subscribe(self.keys.ack, self._on_ack)
        self.io.subscribe(self.keys.planner_ack, self._on_ack)
        self.io.subscribe(self.keys.all_status, self._on_status)
        self.io.subscribe(self.keys.all_heartbeats, self._on_heartbeat)

    # -- callbacks ----------------------------------------------------------------------------
    def _on_state(self, sample: zenoh.Sample) -> None:
        st = self.io.decode("state", self.codec.decode_state, sample)
        if st is not None:
            with self._lock:
                self._state = st
                self._states.append(st)

    def _on_plan(self, sample: zenoh.Sample) -> None:
        plan = self.io.decode("plan", self.codec.decode_plan, sample)
        if plan is not None:
            with self._lock:
                self._plan = plan
                self._plans.append(plan)

    def _on_ack(self, sample: zenoh.Sample) -> None:
        ack = self.io.decode("ack", self.codec.decode_ack, sample)
        if ack is not None:
            with self._ack_cv:
                if ack.id in self._pending:
                    self._acks[ack.id] = ack
                    self._ack_cv.notify_all()

    def _on_status(self, sample: zenoh.Sample) -> None:
        st = self.io.decode("status", self.codec.decode_status, sample)
        if st is not None:
            with self._lock:
                self._status[st.node] = st

    def _on_heartbeat(self, sample: zenoh.Sample) -> None:
        hb = self.io.decode("heartbeat", self.codec.decode_heartbeat, sample)
        if hb is not None:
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
        """The last status of ``node`` ("device", "planner"), None before the first."""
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
        """Sends a device command and waits up to ``timeout`` [s] for its acknowledgement."""
        if kind not in s.COMMAND_KINDS:
            raise BridgeError(f"unknown command {kind!r}; use one of {sorted(s.COMMAND_KINDS)}")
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

    def configure_planner(
        self, kind: str, timeout: float = 2.0, **args: s.ConfigValue
    ) -> CommandResult:
        """Sends a planner setting (e.g. ``set_controller``, ``set_hyper``, ``load_model``)
        and waits for the planner's acknowledgement; it applies between planning cycles."""
        cid = self._new_id()
        wire = s.PlannerCommandWire(
            v=s.SCHEMA_VERSION,
            device=self.keys.device_id,
            id=cid,
            kind=kind,
            args=args,
            sender=self.boot,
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
