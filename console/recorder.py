"""Rerun logging of a session from its own thread, in batches, with the device clock.

The console's poll loop hands every drained batch of states and plans to :meth:`Recorder.submit`
(a queue put: no Rerun call on the caller's thread); the recorder thread converts the batch to
columns, sends them with ``send_columns`` (one call per stream and batch, not per sample),
and feeds the same columns to the live :class:`~console.metrics.MetricsAccumulator`.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from console.backend import PlannerStatus
from console.metrics import MODE_CODES, MetricsAccumulator, SessionMetrics
from core.errors import ConfigError
from core.types import ExoState, PlanSegment
from layouts import paths as ep
from layouts.blueprints import live_blueprint


@dataclass(frozen=True)
class RecorderConfig:
    """Where and how a session is recorded."""

    rrd_path: Path
    """The session's .rrd file (in the data folder)."""
    recording_id: str
    """Rerun recording id (also the session name)."""
    grpc_port: int | None = None
    """Serve the stream to a viewer on 127.0.0.1:port as well [-] (None: file only)."""


@dataclass(frozen=True)
class _Batch:
    states: list[ExoState]
    plans: list[PlanSegment]
    status: PlannerStatus | None


@dataclass(frozen=True)
class _Event:
    text: str
    level: str


def to_ns(t: float) -> int:
    """Device time [s] -> integer nanoseconds, the resolution Rerun stores."""
    return round(t * 1e9)


class Recorder:
    """Owns the session's RecordingStream and logs from a background thread."""

    def __init__(self, config: RecorderConfig) -> None:
        if config.rrd_path.suffix != ".rrd":
            raise ConfigError(f"recording path must end in .rrd, got {config.rrd_path}")
        config.rrd_path.parent.mkdir(parents=True, exist_ok=True)
        self.config = config
        self._rec = rr.RecordingStream(ep.APP_ID, recording_id=config.recording_id)
        sinks: list = [rr.FileSink(str(config.rrd_path))]
        if config.grpc_port is not None:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=config.grpc_port))
        self._rec.set_sinks(*sinks, default_blueprint=live_blueprint())
        self._log_series_names()
        self._queue: queue.Queue[_Batch | _Event | None] = queue.Queue()
        self._metrics = MetricsAccumulator()
        self._lock = threading.Lock()
        self._plan: PlanSegment | None = None
        self._t_last_ns = 0
        self._offset_ns = 0
        self._logged = False
        self._thread = threading.Thread(target=self._run, name="rerun-recorder", daemon=True)
        self._thread.start()

    def _log_series_names(self) -> None:
        """Static legend names of the multi-column scalar streams."""
        xyz = ["x", "y", "z"]
        names = {
            ep.COM_LEFT: [f"CoM {a} rel. L" for a in xyz],
            ep.COM_RIGHT: [f"CoM {a} rel. R" for a in xyz],
            ep.REF_COM_LEFT: [f"ref CoM {a} rel. L" for a in xyz],
            ep.REF_COM_RIGHT: [f"ref CoM {a} rel. R" for a in xyz],
            ep.COP_LEFT: ["CoP x rel. L", "CoP y rel. L"],
            ep.COP_RIGHT: ["CoP x rel. R", "CoP y rel. R"],
            ep.COM_WORLD: [f"CoM {a} world" for a in xyz],
        }
        for path, labels in names.items():
            self._rec.log(path, rr.SeriesLines(names=labels), static=True)

    # --- caller side (any thread, cheap) -------------------------------------------------
    def submit(
        self, states: list[ExoState], plans: list[PlanSegment], status: PlannerStatus | None
    ) -> None:
        """Queues a batch of states/plans (oldest first) and the planner status after it."""
        if states or plans:
            self._queue.put(_Batch(states, plans, status))

    def event(self, text: str, level: str = "INFO") -> None:
        """Queues an event (profile change, G rebuild, fault...) at the latest device time."""
        self._queue.put(_Event(text, level))

    def metrics(self) -> SessionMetrics:
        """The live session metrics of everything logged so far."""
        with self._lock:
            return self._metrics.result()

    def close(self) -> SessionMetrics:
        """Logs what is queued, flushes the file and returns the final metrics."""
        self._queue.put(None)
        self._thread.join(timeout=10.0)
        self._rec.flush(timeout_sec=10.0)
        self._rec.disconnect()
        return self.metrics()

    def wait_idle(self) -> None:
        """Blocks until everything queued so far is logged (tests, shutdown)."""
        self._queue.join()

    # --- recorder thread -----------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if isinstance(item, _Event):
                    self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(self._t_last_ns, "ns"))
                    self._rec.log(ep.EVENTS, rr.TextLog(item.text, level=item.level))
                else:
                    self._log_batch(item)
            finally:
                self._queue.task_done()

    def _references(self, states: list[ExoState], plans: list[PlanSegment]) -> np.ndarray:
        """Planned eta at each state's time from the newest plan stamped at or before it."""
        ref = np.full((len(states), 6), np.nan)
        pending = sorted(plans, key=lambda p: p.stamp)
        j = 0
        for i, st in enumerate(states):
            while j < len(pending) and pending[j].stamp <= st.t:
                self._plan = pending[j]
                j += 1
            if self._plan is not None and self._plan.covers(st.t):
                ref[i] = self._plan.sample(st.t)[0]
        if j < len(pending):
            self._plan = pending[-1]
        return ref

    def _log_batch(self, batch: _Batch) -> None:
        states = batch.states
        if states:
            self._log_states(states, self._references(states, batch.plans))
        elif batch.plans:
            self._plan = max(batch.plans, key=lambda p: p.stamp)
        if batch.status is not None and states:
            self._log_status(batch.status)
        if self._plan is not None and states:
            self._log_world(states[-1], self._plan)

    def _session_ns(self, states: list[ExoState]) -> np.ndarray:
        """Device times as a monotonic session clock [ns]: when the device's clock restarts
        (a profile change rebuilds the simulator at t = 0) an offset keeps time increasing."""
        ns = np.array([to_ns(s.t) for s in states], dtype=np.int64) + self._offset_ns
        prev = self._t_last_ns if self._logged else None
        base = ns if prev is None else np.concatenate([[prev], ns])
        if np.all(np.diff(base) > 0):
            return ns
        for i in range(len(ns)):
            if prev is not None and ns[i] <= prev:
                shift = prev - int(ns[i]) + 1_000_000  # resume 1 ms after the last sample
                self._offset_ns += shift
                ns[i:] += shift
                self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(prev, "ns"))
                self._rec.log(ep.EVENTS, rr.TextLog(
                    f"device clock restarted at t={states[i].t:.3f} s: session time goes on "
                    f"(offset {self._offset_ns / 1e9:.3f} s)", level="INFO"))  # fmt: skip
            prev = int(ns[i])
        return ns

    def _log_states(self, states: list[ExoState], ref: np.ndarray) -> None:
        ns = self._session_ns(states)
        t = ns / 1e9
        eta = np.array([s.eta for s in states])
        mu = np.array([s.mu for s in states])
        com = np.array([s.com for s in states])
        mode = np.array([MODE_CODES.get(s.mode, 0) for s in states], dtype=np.int64)
        faults = np.array([s.faults for s in states], dtype=np.int64)
        steps = np.array([s.step_index for s in states], dtype=np.int64)
        stance = np.array([s.stance for s in states], dtype=np.int64)
        q = np.array([s.q for s in states])
        idx = [rr.TimeColumn(ep.TIMELINE, duration=ns.astype("timedelta64[ns]"))]
        for path, values in (
            (ep.COM_LEFT, eta[:, :3]),
            (ep.COM_RIGHT, eta[:, 3:]),
            (ep.COP_LEFT, mu[:, :2]),
            (ep.COP_RIGHT, mu[:, 2:]),
            (ep.REF_COM_LEFT, ref[:, :3]),
            (ep.REF_COM_RIGHT, ref[:, 3:]),
            (ep.COM_WORLD, com),
            (ep.MODE, mode.astype(float)),
            (ep.FAULTS, faults.astype(float)),
            (ep.STEP, steps.astype(float)),
            (ep.STANCE, stance.astype(float)),
            (ep.JOINTS, q),
        ):
            self._rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=values))
        self._t_last_ns = int(ns[-1])
        self._logged = True
        with self._lock:
            self._metrics.add_batch(t, eta, ref, com[:, 0], mode, faults, steps)

    def _log_status(self, status: PlannerStatus) -> None:
        self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(self._t_last_ns, "ns"))
        self._rec.log(ep.SOLVE_MS, rr.Scalars(status.solve_ms))
        self._rec.log(ep.STALE, rr.Scalars(float(status.stale)))
        self._rec.log(ep.FAILED, rr.Scalars(float(status.failed)))

    def _log_world(self, st: ExoState, plan: PlanSegment) -> None:
        self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(self._t_last_ns, "ns"))
        w = ep.WORLD
        self._rec.log(f"{w}/com", rr.Points3D([st.com], radii=0.03, colors=[(230, 80, 60)]))
        cop = [st.cop[0], st.cop[1], 0.0]
        self._rec.log(f"{w}/cop", rr.Points3D([cop], radii=0.02, colors=[(60, 120, 230)]))
        self._rec.log(
            f"{w}/feet", rr.Points3D([st.foot_l, st.foot_r], radii=0.03, colors=[(90, 90, 90)])
        )
        foot = st.foot_l
        path = foot[None, :] + plan.eta[:, :3]
        self._rec.log(f"{w}/plan", rr.LineStrips3D([path], colors=[(250, 170, 30)]))
