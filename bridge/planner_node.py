"""The planner node: subscribes the device state, replans at 100 Hz of device time, publishes
timestamped plan segments and a heartbeat.

The planner itself is any :class:`PlannerBackend` (nominal, LIP-MPC or DDPC from ``core``);
this node only moves data. States arrive on a Zenoh thread and are queued; a worker thread feeds
every state to the planner and solves whenever device time enters a new replanning slot (10 ms
by default). Fault injection (added delay, random drops) is built in for the fault tests.
"""

from __future__ import annotations

import heapq
import logging
import math
import random
import threading
import time
from collections import deque
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import zenoh

from bridge import limits
from bridge import schema as s
from bridge.codec import MsgpackCodec
from bridge.keys import NODE_PLANNER
from bridge.liveness import HEARTBEAT_PERIOD
from bridge.node_io import NodeIO
from bridge.seqwatch import SeqWatch
from core.errors import ConfigError, DdpcError
from core.types import ExoState, Fault, PlanSegment

log = logging.getLogger("bridge.planner_node")

CONFIGS_MAX = 16
"""Planner settings waiting at most; more are refused with the reason [-]."""


class PlannerBackend(Protocol):
    """What the planner node drives (see ``core``'s planners)."""

    source: str
    """The planner's registry name (:func:`core.planners.names`)."""

    def observe(self, state: ExoState) -> None:
        """Takes every received state (keeps what the planner needs, e.g. the T_ini window)."""

    def plan(self, state: ExoState) -> PlanSegment | None:
        """Solves from the latest state; raises SolverError (or another DdpcError) on failure.

        None means "no plan of mine now": the node sends a nominal segment (the device tracks
        its own nominal reference over it)."""


@dataclass(frozen=True)
class PlannerNodeConfig:
    """Settings of the planner node."""

    device_id: str
    """Device id to plan for [-]."""
    replan_period: float = 0.01
    """Replanning slot on device time (100 Hz) [s]."""
    heartbeat_period: float = HEARTBEAT_PERIOD
    """Period of the planner heartbeat [s]."""
    status_period: float = 0.2
    """Period of the status (counters) message [s]."""
    delay: float = 0.0
    """Fault injection: wall-clock delay added before publishing each plan [s]."""
    drop: float = 0.0
    """Fault injection: fraction of plans silently not published [-]."""
    seed: int = 0
    """Seed of the drop draw [-]."""
    codec: str = "msgpack"
    """Wire codec: "msgpack" (default) or "json" (naive, benchmark only)."""
    nominal_span: float = 0.4
    """Time a nominal segment (planner returned no plan) covers [s]."""
    sign: bool = True
    """Sign every message with a key made at start, the boot id its fingerprint, so that no
    other holder of the planner's certificate can speak for this process
    (:mod:`bridge.signing`) [-]."""

    def __post_init__(self) -> None:
        if not self.nominal_span > 0:
            raise ConfigError(f"nominal_span must be > 0 s, got {self.nominal_span}")
        if not self.replan_period > 0 or not self.heartbeat_period > 0:
            raise ConfigError("replan_period and heartbeat_period must be > 0 s")
        if not 0.0 <= self.drop < 1.0 or not self.delay >= 0.0:
            raise ConfigError(
                f"drop must be in [0, 1) and delay >= 0 s, got {self.drop}, {self.delay}"
            )


class PlannerNode:
    """Runs a planner backend against one device over an open session (caller owns it).

    Args:
        session: An open Zenoh session.
        planner: The planner to drive.
        config: Node settings.
    """

    def __init__(self, session: zenoh.Session, planner: PlannerBackend, config: PlannerNodeConfig):
        self.config = config
        self.planner = planner
        self.io = NodeIO.for_node(
            session, config.device_id, NODE_PLANNER, config.codec, sign=config.sign
        )
        self.keys, self.counters, self.boot = self.io.keys, self.io.counters, self.io.boot
        self.codec: MsgpackCodec = self.io.codec
        self.last_state: ExoState | None = None
        self.last_solve_ms = 0.0
        self.max_solve_ms = 0.0
        self.failing = False
        self.solve_error = ""
        """Why the last failed solve failed ("" before any)."""
        self._rng = random.Random(config.seed)
        self._states: deque[ExoState] = deque(maxlen=2000)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._slot = -1
        self._due = False
        self.state_seq = SeqWatch()
        """Sequence accounting of the received device states."""
        self._planned_slot = -1
        self._seq = 0
        self._delayed: list[tuple[float, int, bytes]] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._pulse_thread: threading.Thread | None = None
        self._hb_seq = 0
        self._configs: deque[s.PlannerCommandWire] = deque()
        self._config_senders = limits.SenderLimiter(
            limits.PLANNER_COMMAND.sender_rate, limits.PLANNER_COMMAND.sender_burst
        )
        self._refusals = limits.TokenBucket(50.0, 50.0)
        self._announced = ""
        self._last_t = -math.inf
        self.io.publisher("plan", self.keys.plan, drop=True)
        self.io.publisher("ack", self.keys.planner_ack, drop=False)
        self.io.publisher("ack_refuse", self.keys.planner_ack, drop=True)
        self.io.subscribe(self.keys.state, "state", self._on_state, limits.STATE)
        self.io.subscribe(
            self.keys.planner_cmd, "planner_cmd", self._on_config, limits.PLANNER_COMMAND
        )

    def _on_config(self, data: bytes) -> None:
        cmd = self.io.decode("planner_cmd", self.codec.decode_planner_command, data)
        if cmd is None:
            return
        if not self._config_senders.take(cmd.sender):
            self._refuse(cmd, "rate", "too many planner settings from this sender: slow down")
        elif len(self._configs) >= CONFIGS_MAX:
            self._refuse(cmd, "queue_full", f"{CONFIGS_MAX} planner settings waiting: send "
                         "it again later")  # fmt: skip
        else:
            self._configs.append(cmd)
            self._wake.set()

    def _refuse(self, cmd: s.PlannerCommandWire, reason: str, message: str) -> None:
        self.counters.inc(f"config_refused_{reason}")
        if self._refusals.take():
            self.io.ack(cmd.id, False, message, "ack_refuse")

    def _configure(self, cmd: s.PlannerCommandWire) -> None:
        """Applies a setting between planning cycles and acknowledges it (any failure is a
        refusal with its message, never an exception in the planning thread)."""
        configure = getattr(self.planner, "configure", None)
        try:
            if configure is None:
                raise ConfigError(f"planner {self.planner.source} takes no settings")
            args = {**cmd.args, "model_bytes": cmd.blob} if cmd.blob else cmd.args
            message = str(configure(cmd.kind, **args) or "applied")
            ok = True
        except DdpcError as exc:
            ok, message = False, exc.message
        except Exception as exc:  # a planner bug must not end planning
            log.exception("planner setting %s failed", cmd.kind)
            ok, message = False, f"setting {cmd.kind} failed: {type(exc).__name__}: {exc}"
        self.counters.inc("config_ok" if ok else "config_refused")
        self.io.ack(cmd.id, ok, message[:500])

    def _on_state(self, data: bytes) -> None:
        st = self.io.decode("state", self.codec.decode_state, data)
        if st is None:
            return
        if st.t < self._last_t - 1.0:
            self.counters.inc("device_time_back")  # another device process: its clock began again
            log.warning("device time went back from %.3f s to %.3f s", self._last_t, st.t)
        self._last_t = st.t
        opened = self.state_seq.see(st.seq)
        if opened:
            self.counters.inc("state_gap", opened)
        self._states.append(st)
        slot = math.floor(st.t / self.config.replan_period + 1e-6)
        if slot != self._slot:
            self._slot = slot
            self._due = True
            self._wake.set()

    # -- worker ------------------------------------------------------------------------------
    def start(self) -> None:
        """Starts the worker (planning) and pulse (heartbeat, status, delayed plans) threads."""
        self._thread = threading.Thread(target=self._work, name="planner-node", daemon=True)
        self._pulse_thread = threading.Thread(target=self._pulse, name="planner-pulse", daemon=True)
        self._thread.start()
        self._pulse_thread.start()

    def _work(self) -> None:
        while not self._stop.is_set():
            if self._wake.wait(0.05):
                self._wake.clear()
                while self._configs:
                    self._configure(self._configs.popleft())
                if self._due:  # a new replanning slot (not just a setting)
                    self._due = False
                    self._replan()

    def _pulse(self) -> None:
        """Liveness apart from planning: a slow solve must not stop the heartbeat (plan
        freshness is the device's staleness ladder's business)."""
        next_hb = next_status = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + self.config.heartbeat_period
                self._heartbeat()
            if now >= next_status:
                next_status = now + self.config.status_period
                self._status()
            self._flush_delayed()
            wake = next_hb - time.monotonic()
            with self._lock:
                if self._delayed:
                    wake = min(wake, self._delayed[0][0] - time.perf_counter())
            self._stop.wait(max(wake, 0.0005))

    def _replan(self) -> None:
        st = None
        while self._states:
            st = self._states.popleft()
            self.planner.observe(st)
        if st is None:
            return
        slot = math.floor(st.t / self.config.replan_period + 1e-6)
        if self._planned_slot >= 0 and slot > self._planned_slot + 1:
            self.counters.inc("replan_skipped", slot - self._planned_slot - 1)
        self._planned_slot = slot
        self.last_state = st
        t0 = time.perf_counter()
        try:
            seg = self.planner.plan(st)
        except DdpcError as exc:
            self.failing = True
            self.solve_error = exc.message
            self.counters.inc("solve_failed")
            log.warning("plan failed at t=%.3f: %s", st.t, exc.message)
            return
        self.failing = False
        self.last_solve_ms = (time.perf_counter() - t0) * 1e3
        self.max_solve_ms = max(self.max_solve_ms, self.last_solve_ms)
        self._seq += 1
        if seg is None:
            seg = self._nominal_segment(st)
            self.counters.inc("plan_nominal")
        seg = replace(seg, seq=self._seq, stamp=st.t)
        self.counters.inc("plan_solved")
        if self.config.drop and self._rng.random() < self.config.drop:
            self.counters.inc("plan_dropped_injected")
            return
        if self.planner.source != self._announced:
            self._status()  # the device checks a plan's source against the status: say it first
        payload = self.codec.encode_plan(seg, self.config.device_id, self.boot, self.last_solve_ms)
        if self.config.delay > 0:
            with self._lock:
                due = time.perf_counter() + self.config.delay
                heapq.heappush(self._delayed, (due, self._seq, payload))
            return
        self._publish(payload)

    def _nominal_segment(self, st: ExoState) -> PlanSegment:
        """ "Track your nominal reference until t + nominal_span": sent when the planner has
        no plan of its own (nominal controller, or outside the steps it plans); the two
        points are the measured state, for display only."""
        eta, mu = np.vstack([st.eta, st.eta]), np.vstack([st.mu, st.mu])
        return PlanSegment(
            t0=st.t,
            dt=self.config.nominal_span,
            eta=eta,
            mu=mu,
            source="nominal",
            status="nominal",
            stance=st.stance,
        )

    def _flush_delayed(self) -> None:
        now = time.perf_counter()
        while True:
            with self._lock:
                if not self._delayed or self._delayed[0][0] > now:
                    return
                payload = heapq.heappop(self._delayed)[2]
            self._publish(payload)

    def _publish(self, payload: bytes) -> None:
        self.io.put("plan", payload)
        self.counters.inc("plan_tx")

    def _heartbeat(self) -> None:
        self._hb_seq += 1
        faults = Fault.QP_FAILURE if self.failing else 0
        t = self.last_state.t if self.last_state is not None else -1.0
        self.io.heartbeat(self._hb_seq, t, "planning", faults)

    def _status(self) -> None:
        self._announced = self.planner.source
        info = {
            "controller": self.planner.source,
            "solve_ms": f"{self.last_solve_ms:.3f}",
            "solve_ms_max": f"{self.max_solve_ms:.3f}",
            "model_id": str(getattr(self.planner, "model_id", "")),
            "solve_error": self.solve_error,
        }
        t = self.last_state.t if self.last_state is not None else -1.0
        faults = Fault.QP_FAILURE if self.failing else 0
        report = getattr(self.planner, "config_report", None)  # a configurable planner's
        config = report() if report is not None else None
        self.io.status(self._hb_seq, t, "planning", faults, self.counters.snapshot(), info, config)

    def stop(self) -> None:
        """Stops the worker (joins it) and undeclares the node's Zenoh entities."""
        self._stop.set()
        self._wake.set()
        for th in (self._thread, self._pulse_thread):
            if th is not None:
                th.join(timeout=2.0)
        self._thread = self._pulse_thread = None
        self.io.close()
