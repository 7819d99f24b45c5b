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
import threading
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import rerun as rr

from console.backend import PlannerStatus
from console.lean import Footholds, Lean, Reducer, Rows, ViewRows, to_ns
from console.metrics import MetricsAccumulator, SessionMetrics
from console.record_columns import concat_rows, send_rows, send_status, send_view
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
    metrics_s: float = 0.5
    """Session time gathered before the live metrics take the new rows [s]."""
    max_backlog: int = 30_000
    """States that may wait for the recorder thread before the oldest are dropped (and an
    event says how many) [-]: 30 s of the 1 kHz stream, tens of MB."""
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


def _key(status: PlannerStatus | None) -> tuple[str, str] | None:
    return None if status is None else (status.controller, status.model_id)


class _Inbox:
    """The recorder thread's queue. A batch put while the one before it still waits, under the
    same planner configuration, is merged into it: when the thread falls behind (a busy
    machine) it catches up on fewer, larger batches instead of a growing backlog. Beyond
    ``max_states`` waiting states the oldest are dropped and counted (memory stays bounded)."""

    def __init__(self, max_states: int) -> None:
        self._items: deque[_Batch | _Text | None] = deque()
        self._cv = threading.Condition()
        self._states = 0
        self._busy = False
        self.max_states = max_states
        self.dropped = 0
        """States dropped because the thread fell too far behind [-]."""

    def put(self, item: _Batch | _Text | None) -> None:
        with self._cv:
            last = self._items[-1] if self._items else None
            if isinstance(item, _Batch) and isinstance(last, _Batch) and \
                    _key(last.status) == _key(item.status):  # fmt: skip
                self._items[-1] = _Batch(last.states + item.states, last.plans + item.plans,
                                         item.status)  # fmt: skip
            else:
                self._items.append(item)
            if isinstance(item, _Batch):
                self._states += len(item.states)
            while self._states > self.max_states and isinstance(self._items[0], _Batch):
                old = self._items.popleft()
                self._states -= len(old.states)  # type: ignore[union-attr]
                self.dropped += len(old.states)  # type: ignore[union-attr]
            self._cv.notify_all()

    def take(self) -> list[_Batch | _Text | None]:
        """Everything waiting (blocks until there is something)."""
        with self._cv:
            while not self._items:
                self._cv.wait()
            out, self._items = list(self._items), deque()
            self._states, self._busy = 0, True
            return out

    def done(self) -> None:
        with self._cv:
            self._busy = False
            self._cv.notify_all()

    def pending(self) -> int:
        """States waiting [-]."""
        with self._cv:
            return self._states

    def empty(self) -> bool:
        with self._cv:
            return not self._items

    def wait_idle(self) -> None:
        with self._cv:
            while self._items or self._busy:
                self._cv.wait()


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
        self._queue = _Inbox(config.max_backlog)
        self._reducer = Reducer()
        self._metrics = MetricsAccumulator()
        self._lock = threading.Lock()
        self._configs: dict[tuple[str, str], int] = {}
        self._notes: list[Note] = []
        self._pending = _Pending()
        self._flushed_ns = 0
        self._unmetered: tuple[list[Rows], list[Footholds]] = ([], [])
        self._metered_ns = 0
        self._sent_flags: np.ndarray | None = None
        self._thread = threading.Thread(target=self._run, name="rerun-recorder", daemon=True)
        self._thread.start()

    def _log_info(self) -> None:
        doc = json.dumps(self.info.as_dict())
        self._rec.log(ep.INFO, rr.TextDocument(doc, media_type="text/plain"), static=True)

    def set_user(self, user: str) -> None:
        """Whose session this is from now on (a preset was loaded): the info document is
        logged again (the newest wins) and the summary names this user."""
        with self._lock:
            self.info = replace(self.info, user=user)
        self._log_info()

    def _log_static(self) -> None:
        """The info document and the legend names of the multi-column streams."""
        xyz = ("x", "y", "z")
        rec = self._rec
        self._log_info()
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
        """The live session metrics (up to :attr:`RecorderConfig.metrics_s` behind)."""
        with self._lock:
            return self._metrics.result()

    def summary(self) -> SessionSummary:
        """The live session summary (metrics, controllers used, notes)."""
        with self._lock:
            m = self._metrics.result()
            configs = {code: key for key, code in self._configs.items()}
            notes = tuple(self._notes)
            info = self.info
        uses = tuple(ControllerUse(code, *configs[code], m.walking_by_config.get(code, 0.0))
                     for code in sorted(configs))  # fmt: skip
        return SessionSummary(info, m, uses, notes)

    def close(self) -> SessionMetrics:
        """Logs what is queued, flushes the file and returns the final metrics (the whole
        summary: :meth:`summary`, after the close too)."""
        self._queue.put(None)
        self._thread.join(timeout=30.0)
        self._rec.flush(timeout_sec=10.0)
        self._rec.disconnect()
        return self.metrics()

    def wait_idle(self) -> None:
        """Blocks until everything queued so far is logged (tests, shutdown)."""
        self._queue.wait_idle()

    def backlog(self) -> int:
        """States waiting for the recorder thread [-]."""
        return self._queue.pending()

    # --- recorder thread -----------------------------------------------------------------
    def _run(self) -> None:
        dropped = 0
        while True:
            items = self._queue.take()
            try:
                if self._queue.dropped != dropped:
                    self._log_text(_Text(ep.EVENTS, f"the recorder fell behind: "
                                         f"{self._queue.dropped - dropped} states dropped",
                                         "WARN"))  # fmt: skip
                    dropped = self._queue.dropped
                for item in items:
                    if item is None:
                        self._finish()
                        return
                    if isinstance(item, _Text):
                        self._log_text(item)
                    else:
                        self._log_batch(item)
                if self._reducer.last_ns - self._flushed_ns >= to_ns(self.config.flush_s):
                    self._flush()
            finally:
                self._queue.done()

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
        self._meter(lean.rows, lean.footholds)
        p = self._pending
        p.rows.append(lean.rows)
        p.holds.append(lean.footholds)
        p.view.append(lean.view)
        if batch.status is not None:
            s = batch.status
            p.status.append((self._reducer.last_ns, s.solve_ms, s.stale, s.failed))

    def _meter(self, rows: Rows, holds: Footholds, force: bool = False) -> None:
        """Feeds the live metrics every ``metrics_s`` of session time (in one call: the
        accumulator's cost is per call, and its result does not depend on the batching)."""
        rs, hs = self._unmetered
        rs.append(rows)
        hs.append(holds)
        if not force and self._reducer.last_ns - self._metered_ns < to_ns(self.config.metrics_s):
            return
        self._metered_ns = self._reducer.last_ns
        with self._lock:
            self._metrics.add(concat_rows(rs))
            for h in hs:
                self._metrics.add_footholds(h)
        self._unmetered = ([], [])

    def _finish(self) -> None:
        """The last sample as a row (the metrics cover the whole session), then a flush."""
        lean = self._reducer.finish()
        self._meter(lean.rows, lean.footholds, force=True)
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
