"""Rerun recording of a session from its own thread: the lean rows, in large column chunks.

The console's poll loop hands every drained batch of states and plans to :meth:`Recorder.submit`
(a queue put: no Rerun call on the caller's thread). The recorder thread reduces the batch
(:class:`console.lean.Reducer`: rows on the planner's 20 ms grid plus every discrete change,
footholds, view rows), feeds the rows to the live :class:`~console.metrics.MetricsAccumulator`
and, every :attr:`RecorderConfig.flush_s` of session time, sends what it gathered with
``send_columns`` (one chunk per stream and flush: Rerun's per-chunk costs, in the file, the
viewer and replay, scale with the number of chunks). Events and the operator's notes go
through Rerun's micro-batcher at once.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr

from console.backend import PlannerStatus
from console.lean import Footholds, Lean, Reducer, Rows, ViewRows, to_ns
from console.metrics import MetricsAccumulator, SessionMetrics
from console.record_columns import send_rows, send_status, send_view
from console.summary import ControllerUse, Note, SessionInfo, SessionSummary
from core.errors import ConfigError
from core.types import ExoState, PlanSegment
from layouts import paths as ep
from layouts.blueprints import live_blueprint

__all__ = ["Recorder", "RecorderConfig", "SessionMetrics", "to_ns"]

NOTE_LEVELS = ("NOTE", "MARK")
"""Levels of the operator's annotations (a typed note, a bookmark)."""


@dataclass(frozen=True)
class RecorderConfig:
    """Where and how a session is recorded."""

    rrd_path: Path
    """The session's .rrd file (in the data folder)."""
    recording_id: str
    """Rerun recording id (also the session name)."""
    grpc_port: int | None = None
    """Serve the stream to a viewer on 127.0.0.1:port as well [-] (None: file only)."""
    user: str = ""
    """Whose session it is (the preset's user, else the profile name) [-]."""
    flush_s: float = 5.0
    """Session time gathered before the row streams are sent as one chunk each [s]."""
    info: dict = field(default_factory=dict)
    """More facts for the session's info document (profile, software version...)."""

    def __post_init__(self) -> None:
        if self.rrd_path.suffix != ".rrd":
            raise ConfigError(f"recording path must end in .rrd, got {self.rrd_path}")
        if not 0.05 <= self.flush_s <= 30.0:
            raise ConfigError(f"flush_s must lie in [0.05, 30] s, got {self.flush_s}")


@dataclass(frozen=True)
class _Batch:
    states: list[ExoState]
    plans: list[PlanSegment]
    status: PlannerStatus | None


@dataclass(frozen=True)
class _Text:
    path: str
    text: str
    level: str


class _Pending:
    """What the recorder thread gathered since its last flush."""

    def __init__(self) -> None:
        self.rows: list[Rows] = []
        self.holds: list[Footholds] = []
        self.view: list[ViewRows] = []
        self.status: list[tuple[int, float, int, int]] = []  # t [ns], solve ms, stale, failed

    def __bool__(self) -> bool:
        return bool(self.rows or self.holds or self.view or self.status)


class Recorder:
    """Owns the session's RecordingStream and logs from a background thread."""

    def __init__(self, config: RecorderConfig) -> None:
        config.rrd_path.parent.mkdir(parents=True, exist_ok=True)
        self.config = config
        self.info = SessionInfo(
            session=config.recording_id, user=config.user, format=ep.FORMAT,
            started=time.strftime("%Y-%m-%dT%H:%M:%S%z"), extra=dict(config.info),
        )  # fmt: skip
        self._rec = rr.RecordingStream(ep.APP_ID, recording_id=config.recording_id)
        sinks: list = [rr.FileSink(str(config.rrd_path))]
        if config.grpc_port is not None:
            sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=config.grpc_port))
        self._rec.set_sinks(*sinks, default_blueprint=live_blueprint())
        self._log_static()
        self._queue: queue.Queue[_Batch | _Text | None] = queue.Queue()
        self._reducer = Reducer()
        self._metrics = MetricsAccumulator()
        self._lock = threading.Lock()
        self._configs: dict[tuple[str, str], int] = {}
        self._notes: list[Note] = []
        self._pending = _Pending()
        self._flushed_ns = 0
        self._sent_flags: np.ndarray | None = None
        self._thread = threading.Thread(target=self._run, name="rerun-recorder", daemon=True)
        self._thread.start()

    def _log_static(self) -> None:
        """The info document and the legend names of the multi-column streams."""
        xyz = ("x", "y", "z")
        rec = self._rec
        rec.log(ep.INFO, rr.TextDocument(json.dumps(self.info.as_dict()),
                                         media_type="text/plain"), static=True)  # fmt: skip
        for path, foot in ((ep.COM_LEFT, "L"), (ep.COM_RIGHT, "R")):
            names = [f"{w}CoM {a} rel. {foot}" for w in ("", "ref ") for a in xyz]
            rec.log(path, rr.SeriesLines(names=names), static=True)
        rec.log(ep.COP, rr.SeriesLines(names=["CoP x rel. L", "CoP y rel. L", "CoP x rel. R",
                                              "CoP y rel. R"]), static=True)  # fmt: skip
        rec.log(ep.FLAGS, rr.SeriesPoints(names=["mode", "stance", "step", "faults", "config"],
                                          marker_sizes=[2.0] * 5), static=True)  # fmt: skip
        rec.log(ep.FOOTHOLDS, rr.SeriesPoints(
            names=[f"{f} sole {a}" for f in ("left", "right") for a in xyz] + ["mode", "epoch"],
            marker_sizes=[2.0] * 8), static=True)  # fmt: skip
        rec.log(ep.PLANS, rr.SeriesLines(names=["stale plans", "failed solves"]), static=True)
        w = ep.WORLD
        rec.log(f"{w}/com", rr.Points3D.from_fields(radii=0.03, colors=[(230, 80, 60)]),
                static=True)  # fmt: skip
        rec.log(f"{w}/cop", rr.Points3D.from_fields(radii=0.02, colors=[(60, 120, 230)]),
                static=True)  # fmt: skip
        rec.log(f"{w}/feet", rr.Points3D.from_fields(radii=0.03, colors=[(90, 90, 90)]),
                static=True)  # fmt: skip
        rec.log(f"{w}/plan", rr.LineStrips3D.from_fields(colors=[(250, 170, 30)]), static=True)

    # --- caller side (any thread, cheap) -------------------------------------------------
    def submit(
        self, states: list[ExoState], plans: list[PlanSegment], status: PlannerStatus | None
    ) -> None:
        """Queues a batch of states/plans (oldest first) and the planner status after it."""
        if states or plans:
            self._queue.put(_Batch(states, plans, status))

    def event(self, text: str, level: str = "INFO") -> None:
        """Queues an event (profile change, G rebuild, fault...) at the latest session time."""
        self._queue.put(_Text(ep.EVENTS, text, level))

    def note(self, text: str, level: str = "NOTE") -> None:
        """Queues an operator annotation (a note or a bookmark) at the latest session time.

        Raises:
            ConfigError: An unknown level or a note without text.
        """
        if level not in NOTE_LEVELS:
            raise ConfigError(f"note level must be one of {NOTE_LEVELS}, got {level!r}")
        if level == "NOTE" and not text.strip():
            raise ConfigError("a note needs text; type it first (a bookmark needs none)")
        self._queue.put(_Text(ep.NOTES, text.strip() or "bookmark", level))

    def metrics(self) -> SessionMetrics:
        """The live session metrics of everything logged so far."""
        with self._lock:
            return self._metrics.result()

    def summary(self) -> SessionSummary:
        """The live session summary (metrics, controllers used, notes)."""
        with self._lock:
            m = self._metrics.result()
            configs = {code: key for key, code in self._configs.items()}
            notes = tuple(self._notes)
        uses = tuple(ControllerUse(code, *configs[code], m.walking_by_config.get(code, 0.0))
                     for code in sorted(configs))  # fmt: skip
        return SessionSummary(self.info, m, uses, notes)

    def close(self) -> SessionSummary:
        """Logs what is queued, flushes the file and returns the final summary."""
        self._queue.put(None)
        self._thread.join(timeout=30.0)
        self._rec.flush(timeout_sec=10.0)
        self._rec.disconnect()
        return self.summary()

    def wait_idle(self) -> None:
        """Blocks until everything queued so far is logged and sent (tests, shutdown)."""
        self._queue.join()

    # --- recorder thread -----------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    self._finish()
                    return
                if isinstance(item, _Text):
                    self._log_text(item)
                else:
                    self._log_batch(item)
                if self._queue.empty() and (
                    self._reducer.last_ns - self._flushed_ns >= to_ns(self.config.flush_s)
                ):
                    self._flush()
            finally:
                self._queue.task_done()

    def _at_latest(self) -> None:
        self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(self._reducer.last_ns, "ns"))

    def _log_text(self, item: _Text) -> None:
        self._at_latest()
        self._rec.log(item.path, rr.TextLog(item.text, level=item.level))
        if item.path == ep.NOTES:
            with self._lock:
                self._notes.append(Note(self._reducer.last_ns * 1e-9, item.level, item.text))

    def _config_code(self, status: PlannerStatus | None) -> tuple[int, bool]:
        """Code of the planner configuration in ``status`` and whether it is new."""
        if status is None:
            return (max(self._configs.values()) if self._configs else 0), False
        key = (status.controller, status.model_id)
        if key in self._configs:
            return self._configs[key], False
        with self._lock:
            self._configs[key] = len(self._configs) + 1
        return self._configs[key], True

    def _log_batch(self, batch: _Batch) -> None:
        code, new = self._config_code(batch.status)
        lean: Lean = self._reducer.reduce(batch.states, batch.plans, code)
        for t_ns, text in lean.restarts:
            self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(t_ns, "ns"))
            self._rec.log(ep.EVENTS, rr.TextLog(text, level="INFO"))
        if not len(lean.rows):
            return
        if new:
            controller, model = batch.status.controller, batch.status.model_id  # type: ignore[union-attr]
            self._rec.set_time(ep.TIMELINE, duration=np.timedelta64(int(lean.rows.t_ns[0]), "ns"))
            self._rec.log(ep.CONFIG, rr.TextLog(f"config {code}: {controller} {model}".strip()))
        with self._lock:
            self._metrics.add(lean.rows)
            self._metrics.add_footholds(lean.footholds)
        p = self._pending
        p.rows.append(lean.rows)
        p.holds.append(lean.footholds)
        p.view.append(lean.view)
        if batch.status is not None:
            s = batch.status
            p.status.append((self._reducer.last_ns, s.solve_ms, s.stale, s.failed))

    def _finish(self) -> None:
        """The last sample as a row (the metrics cover the whole session), then a flush."""
        lean = self._reducer.finish()
        with self._lock:
            self._metrics.add(lean.rows)
            self._metrics.add_footholds(lean.footholds)
        self._pending.rows.append(lean.rows)
        self._pending.holds.append(lean.footholds)
        self._flush()

    def _flush(self) -> None:
        """Sends what was gathered: one chunk per stream."""
        p, self._pending = self._pending, _Pending()
        self._flushed_ns = self._reducer.last_ns
        if not p:
            return
        self._sent_flags = send_rows(self._rec, p.rows, p.holds, self._sent_flags)
        send_view(self._rec, p.view)
        send_status(self._rec, p.status)
