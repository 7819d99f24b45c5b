"""The device node: runs an exoskeleton backend at its control rate and bridges it to Zenoh.

The backend is anything with the SimulatedExoskeleton-like interface of :class:`ExoBackend`
(the MuJoCo simulation, or a real device's adapter). The node paces it to the wall clock,
publishes its state (every tick or decimated), a heartbeat every ~20 ms and a status with
counters; it takes plans through :class:`bridge.staleness.PlanGate`, executes operator commands
(acknowledging each; E-STOP and stop on their own lane, :mod:`bridge.exo_intake`), watches the
planner's heartbeat and latches faults until a reset. Everything it takes from the wire is
bounded: message sizes and rates (:mod:`bridge.limits`), queues, and the per-sender tables.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from typing import Any

import zenoh

from bridge import limits
from bridge import schema as s
from bridge.codec import DecodedPlan, MsgpackCodec
from bridge.exo_commands import execute, run_lane
from bridge.exo_config import ExoBackend, ExoNodeConfig
from bridge.exo_intake import CommandIntake
from bridge.keys import NODE_DEVICE, NODE_PLANNER
from bridge.liveness import HeartbeatMonitor
from bridge.loop_stats import LoopStats
from bridge.node_io import NodeIO
from bridge.pacing import Pacer
from bridge.seqwatch import SenderTable, SeqWatch
from bridge.signing import SignatureCheck, is_signed_boot
from bridge.staleness import LivePlanner, PlanGate
from core.errors import DdpcError
from core.types import ExoState, Fault

__all__ = ["ExoBackend", "ExoNode", "ExoNodeConfig"]

log = logging.getLogger("bridge.exo_node")

MAX_BOOTS = 8
"""Planner boot ids whose plan numbering the device accounts for (the most recent) [-]."""
HB_VERIFY_RATE = 250.0
"""Signed planner heartbeats verified per second and boot id at most (the planner beats at
50 Hz): bounds the CPU a flood under the live boot id costs (beyond: dropped, counted) [1/s]."""


class ExoNode:
    """Bridges one backend to Zenoh on an open session (the caller owns the session).

    Args:
        session: An open Zenoh session.
        backend: The exoskeleton (simulated or real adapter).
        config: Node settings.
    """

    def __init__(self, session: zenoh.Session, backend: ExoBackend, config: ExoNodeConfig):
        self.config = config
        self.backend = backend
        self.io = NodeIO.for_node(session, config.device_id, NODE_DEVICE, config.codec)
        self.keys, self.counters, self.boot = self.io.keys, self.io.counters, self.io.boot
        self.codec: MsgpackCodec = self.io.codec
        self.gate = PlanGate(config.gate)
        self.planner = HeartbeatMonitor(config.planner_timeout)
        self.node_faults = 0
        """Faults the node latched itself (PLANNER_LOST, STALE_PLAN, ...), until reset."""
        self._fault_lock = threading.Lock()
        self._backend_faults = 0
        self.armed = False
        self.state: ExoState | None = None
        self.rung = "nominal"
        self.rungs: deque[tuple[float, str, float]] = deque(maxlen=5000)
        """The last 5000 ladder transitions: (device time [s], new rung, end of the last
        accepted segment then [s], NaN if none)."""
        self.modes_seen: set[str] = set()
        self.plan_age = float("nan")
        self.lost_age = float("nan")
        """Planner heartbeat age when PLANNER_LOST was last latched [s]."""
        self.stats = LoopStats(record=config.record_round_trips)
        """Tick work, overruns, state-publish times (and round trips when recording)."""
        self._plans: deque[DecodedPlan] = deque(maxlen=64)
        """Plans waiting for the loop (from the live planner, signature checked)."""
        self.signatures = SignatureCheck()
        """Checks that a message under a signed planner boot id comes from that process."""
        self._hb_verify = limits.SenderLimiter(HB_VERIFY_RATE, HB_VERIFY_RATE / 2)
        self._stood_for_loss = False
        self.intake = CommandIntake(self.io, self.counters, self.latch, config.queue_max)
        """The E-STOP/stop lane and the bounded queue of other commands."""
        self.plan_seq: SenderTable[SeqWatch] = SenderTable(MAX_BOOTS, SeqWatch)
        """Plan sequence accounting per planner boot id (the last :data:`MAX_BOOTS`)."""
        self._plan_senders = limits.SenderLimiter(limits.PLAN.sender_rate, limits.PLAN.sender_burst)
        self.planner_source = ""
        """Controller the live planner's status reports ("" before its first status)."""
        self.wire_pushes: deque[tuple[float, float]] = deque()
        """Pushes asked over the wire still acting: (device time they end [s], force [N])."""
        self._next_hb = 0.0
        self._next_status = 0.0
        self._hb_seq = 0
        self.io.publisher("state", self.keys.state, drop=True)
        self.io.publisher("ack", self.keys.ack, drop=False)
        io = self.io
        io.subscribe(self.keys.plan, "plan", self._on_plan, limits.PLAN, attachment=True)
        io.subscribe(self.keys.cmd, "cmd", self._on_cmd, limits.COMMAND)
        io.subscribe(self.keys.lane, "lane", self._on_lane, limits.LANE)
        io.subscribe(self.keys.heartbeat(NODE_PLANNER), "planner_hb", self._on_planner_hb,
                     limits.HEARTBEAT, attachment=True)  # fmt: skip
        io.subscribe(self.keys.status(NODE_PLANNER), "planner_status", self._on_planner_status,
                     limits.STATUS, attachment=True)  # fmt: skip

    # -- Zenoh callbacks (Zenoh threads): decode, validate, queue ----------------------------
    def _on_plan(self, data: bytes, attachment: bytes | None = None) -> None:
        now = time.perf_counter()
        plan = self.io.decode("plan", self.codec.decode_plan, data, self._on_reject)
        if plan is None:
            return
        if self.config.require_planner and plan.boot != self.planner.boot:
            self.counters.inc("plan_rejected_boot")  # not the live planner's: never queued
            return
        if not self._plan_senders.take(plan.boot):
            self.counters.inc("plan_drop_sender_rate")
            return
        if not self.signatures.valid(plan.boot, data, attachment):
            self.counters.inc("plan_rejected_signature")  # under its boot id, not its process's
            return
        opened = self.plan_seq.get(plan.boot).see(plan.segment.seq)
        if opened:
            self.counters.inc("plan_seq_gap", opened)
        self.stats.plan_arrived(plan.segment.stamp, now)
        if len(self._plans) == self._plans.maxlen:
            self.counters.inc("plan_queue_overflow")  # the oldest queued plan is dropped
        self._plans.append(plan)

    def _on_cmd(self, data: bytes) -> None:
        cmd = self.io.decode("cmd", self.codec.decode_command, data, self._on_reject)
        if cmd is not None:
            self.intake.offer(cmd)

    def _on_lane(self, data: bytes) -> None:
        cmd = self.io.decode("lane", self.codec.decode_command, data, self._on_reject)
        if cmd is None:
            return
        if cmd.kind in ("estop", "stop"):
            self.intake.offer(cmd)
        else:
            self.intake.refuse(
                cmd,
                "lane_kind",
                f"only estop and stop travel on "
                f"{self.keys.lane}: send {cmd.kind} on {self.keys.cmd}",
            )

    def submit_command(self, kind: str, value: float = 0.0, profile: str = "") -> None:
        """Queues a local command (same path as a received one, no rate limit; acked with
        id 0)."""
        wire = s.CommandWire(
            v=s.SCHEMA_VERSION,
            device=self.config.device_id,
            id=0,
            kind=kind,
            sender="local",
            value=value,
            profile=profile,
        )
        self.intake.offer(wire, limited=False)

    def profiles(self) -> list[str]:
        """The profile names the backend can load ([] if it loads none)."""
        fn = getattr(self.backend, "profiles", None)
        return list(fn()) if fn is not None else []

    def latch(self, bits: int) -> None:
        """Latches fault bits (from any thread)."""
        with self._fault_lock:
            self.node_faults |= bits

    def clear_node_faults(self) -> None:
        """Clears the node's own latched faults (an operator reset)."""
        with self._fault_lock:
            self.node_faults = 0
        self._stood_for_loss = False

    def _on_reject(self, reason: str) -> None:
        if reason == "nonfinite":
            self.latch(Fault.NONFINITE)

    def _on_planner_hb(self, data: bytes, attachment: bytes | None = None) -> None:
        hb = self.io.decode("planner_hb", self.codec.decode_heartbeat, data)
        if hb is None:
            return
        now = time.monotonic()
        if is_signed_boot(hb.boot) and (
            hb.boot == self.planner.boot or not self.planner.state(now).alive
        ):  # it would count: only from the process whose key that boot id is
            if not self._hb_verify.take(hb.boot):
                self.counters.inc("planner_hb_drop_verify_rate")
                return
            if not self.signatures.valid(hb.boot, data, attachment):
                self.counters.inc("planner_hb_drop_signature")
                return
        took = self.planner.take(hb.boot, now)
        if took == "ignored":
            self.counters.inc("planner_hb_other_boot")  # not the live planner: ignored
            return
        if took == "lapsed":  # silent past the timeout, whether or not a tick looked meanwhile
            self.counters.inc("planner_hb_lapsed")
            self.lost_age = self.planner.last_gap
            self.latch(Fault.PLANNER_LOST)
        if took == "takeover":  # the one it replaces was lost, even if no tick has seen it yet
            self.latch(Fault.PLANNER_LOST)
        if hb.faults & Fault.QP_FAILURE and not self.node_faults & Fault.PLANNER_LOST:
            self.latch(Fault.QP_FAILURE)  # a planner heard after a loss is not believed yet

    def _on_planner_status(self, data: bytes, attachment: bytes | None = None) -> None:
        st = self.io.decode("planner_status", self.codec.decode_status, data)
        if st is None or st.boot != self.planner.boot:
            return
        if not self.signatures.valid(st.boot, data, attachment):
            self.counters.inc("planner_status_drop_signature")
            return
        self.planner_source = st.info.get("controller", "")[:16]

    # -- one control tick (loop thread) ------------------------------------------------------
    @property
    def faults(self) -> int:
        """Latched faults: the backend's and the node's own."""
        return self._backend_faults | self.node_faults

    @property
    def t_now(self) -> float:
        """Device time of the last tick [s]."""
        return self.state.t if self.state is not None else 0.0

    def step(self) -> ExoState:
        """Runs one control period: commands, plans, backend tick, supervision, publish."""
        estop, stops = self.intake.take_lane()
        if estop is not None or stops:
            run_lane(self, estop, stops)
        for cmd in self.intake.take(self.config.cmds_per_tick):
            execute(self, cmd)
        while self._plans:
            self._take_plan(self._plans.popleft())
        self._supervise()
        st = self.backend.tick()
        self._backend_faults = st.faults
        if self.node_faults & ~st.faults:
            st = dataclasses.replace(st, faults=st.faults | self.node_faults)
        self.state = st
        if st.mode not in self.modes_seen:
            self.modes_seen.add(st.mode)
        self._start_if_armed()
        self._update_rung()
        if st.seq % self.config.state_decimation == 0:
            self._publish_state(st)
        self._periodic(time.monotonic())
        return st

    def _publish_state(self, st: ExoState) -> None:
        wall = time.perf_counter()
        payload = self.codec.encode_state(st, self.config.device_id)
        t0 = time.perf_counter()
        self.io.put("state", payload)
        self.stats.state_put(st.seq, st.t, wall, time.perf_counter() - t0)
        self.counters.inc("state_tx")

    def _take_plan(self, plan: DecodedPlan) -> None:
        seg = plan.segment
        live = LivePlanner(self.planner.boot, self.planner_source)
        if not self.config.require_planner:
            live = None
        eta = self.state.eta if self.state is not None else None
        reason = self.gate.reason_to_reject(seg, plan.boot, self.t_now, self.faults, live, eta)
        if reason:
            self.counters.inc(f"plan_rejected_{reason}")
            return
        self.gate.accept(seg, plan.boot)
        self.plan_age = self.t_now - seg.stamp
        self.counters.inc("plan_accepted")
        if self.config.require_planner and seg.source != "nominal":
            self.backend.submit_plan(seg)  # nominal: the controller tracks its own reference

    def _start_if_armed(self) -> None:
        last = self.gate.last
        if self.armed and last is not None and last.t_end >= self.t_now:
            self.armed = False
            self._backend_command("start")

    def _update_rung(self) -> None:
        if not self.config.require_planner:
            self.rung = "nominal"
            return
        lost = bool(self.node_faults & Fault.PLANNER_LOST)
        rung = self.gate.rung(self.t_now, lost)
        walking = self.state is not None and self.state.mode == "walking"
        if rung == "nominal" and walking and self.rung in ("plan", "last"):
            self.latch(Fault.STALE_PLAN)
            self.counters.inc("ladder_to_nominal")
        if rung != self.rung:
            self.counters.inc(f"rung_to_{rung}")
            last = self.gate.last
            self.rungs.append((self.t_now, rung, last.t_end if last else float("nan")))
        self.rung = rung

    def _supervise(self) -> None:
        if not self.config.require_planner:
            return
        if not self.node_faults & Fault.PLANNER_LOST:
            peer = self.planner.state(time.monotonic())
            if not ((peer.seen and not peer.alive) or peer.restarted or peer.lapsed):
                return
            self.latch(Fault.PLANNER_LOST)
            self.counters.inc("planner_lost")
            self.lost_age = peer.age
            log.warning("planner lost (age %.3f s, restarted %s, lapsed %s): stand", peer.age,
                        peer.restarted, peer.lapsed)  # fmt: skip
        if self._stood_for_loss:  # latched here or by a heartbeat callback: stand, once
            return
        self._stood_for_loss = True
        self.armed = False
        if self.state is not None and self.state.mode in ("walking", "stopping"):
            self._backend_command("stop")

    def _backend_command(self, kind: str, **kwargs: Any) -> None:
        try:
            self.backend.command(kind, **kwargs)
        except DdpcError as exc:
            self.counters.inc("backend_refused")
            log.warning("backend refused %s: %s", kind, exc.message)

    # -- heartbeat/status ------------------------------------------------------------------------
    def _periodic(self, now: float) -> None:
        if now >= self._next_hb:
            self._next_hb = now + self.config.heartbeat_period
            self._hb_seq += 1
            st = self.state
            self.io.heartbeat(self._hb_seq, self.t_now, st.mode if st else "idle", self.faults)
        if now >= self._next_status:
            self._next_status = now + self.config.status_period
            info = {
                "rung": self.rung,
                "armed": str(self.armed),
                "planner": self.planner_boot,
                "plan_age_ms": f"{self.plan_age * 1e3:.1f}",
                "planner_hb_max_gap_ms": f"{self.planner.max_gap * 1e3:.1f}",
                "tick_max_ms": f"{self.stats.tick_max * 1e3:.2f}",
            }
            st = self.state
            self.io.status(
                self._hb_seq,
                self.t_now,
                st.mode if st else "idle",
                self.faults,
                self.counters.snapshot(),
                info,
            )

    @property
    def planner_boot(self) -> str:
        """Boot id of the planner last heard ("" if none)."""
        return self.planner.state(time.monotonic()).boot

    # -- running -----------------------------------------------------------------------------------
    def run(
        self, stop: threading.Event, duration: float | None = None, from_walking: bool = False
    ) -> None:
        """Ticks the backend paced to the wall clock until ``stop`` is set.

        Args:
            stop: Set from any thread (or a signal handler) to end the loop.
            duration: Also end after this much device time [s] (None: only on ``stop``).
            from_walking: Count ``duration`` from the first walking tick instead of the start.
        """
        pacer = Pacer(self.backend.dt, self.config.speed, self.config.max_lag)
        start_t = None
        while not stop.is_set():
            t_tick = time.perf_counter()
            st = self.step()
            self.stats.tick(time.perf_counter() - t_tick, pacer.period)
            if start_t is None and (not from_walking or st.mode == "walking"):
                start_t = st.t
            if duration is not None and start_t is not None and st.t - start_t >= duration:
                return
            if pacer.wait_next():
                self.counters.inc("lag_resync")

    def close(self) -> None:
        """Undeclares the node's subscribers and publishers (the session stays open)."""
        self.io.close()
