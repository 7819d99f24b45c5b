"""Reading a session's .rrd back in one streaming pass: its rows, notes and summary.

Uses ``rerun.chunk.RrdReader`` (``rerun.dataframe`` is gone). The row streams of
:mod:`layouts.paths` are joined on time as their chunks arrive (:class:`_RowJoin`), so memory
stays bounded by a few chunks whatever the file's length; the sparse streams (footholds,
planner configurations, notes, events) are small and gathered whole. Values round-trip
exactly, so :func:`summarize` gives the live session's summary.

Format 1 recordings (every 1 kHz state, no info document, before the lean recording) are read
through the same join; they hold no footholds, so their distance is not known (NaN).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from console.lean import Footholds, Rows
from console.metrics import MetricsAccumulator, SessionMetrics
from console.record_columns import concat_rows
from console.summary import ControllerUse, Note, SessionInfo, SessionSummary
from core.errors import DataError
from layouts import paths as ep

_SCALARS = "Scalars:scalars"
_TEXT = "TextLog:text"
_LEVEL = "TextLog:level"
_DOC = "TextDocument:text"
V1_WIDTHS = {
    "com/left": 3, "com/right": 3, "reference/com/left": 3, "reference/com/right": 3,
    "cop/left": 2, "cop/right": 2, "state/mode": 1, "state/stance": 1, "state/step_index": 1,
    "state/faults": 1,
}  # fmt: skip
"""Row streams of a format 1 recording and their widths."""
_TEXTS = (ep.CONFIG, ep.NOTES, ep.EVENTS)


def _v2_rows(t: np.ndarray, v: dict[str, np.ndarray]) -> Rows:
    cl, cr = v[ep.COM_LEFT], v[ep.COM_RIGHT]
    return Rows(t, np.hstack([cl[:, :3], cr[:, :3]]), np.hstack([cl[:, 3:], cr[:, 3:]]),
                v[ep.COP], v[ep.FLAGS].astype(np.int64))  # fmt: skip


def _v1_rows(t: np.ndarray, v: dict[str, np.ndarray]) -> Rows:
    flags = np.zeros((len(t), 5), dtype=np.int64)
    for j, k in enumerate(("state/mode", "state/stance", "state/step_index", "state/faults")):
        flags[:, j] = v[k][:, 0]
    return Rows(t, np.hstack([v["com/left"], v["com/right"]]),
                np.hstack([v["reference/com/left"], v["reference/com/right"]]),
                np.hstack([v["cop/left"], v["cop/right"]]), flags)  # fmt: skip


class _RowJoin:
    """Joins the row streams on time as their chunks arrive (bounded memory).

    ``widths``: streams with one value per row (their times must agree); ``asof``: streams
    holding the value in force from their time on (the flags), each row takes the newest at
    or before its time. Rows are emitted once every stream has reached their time.
    """

    def __init__(self, widths: dict[str, int], asof: dict[str, int], build: Callable,
                 emit: Callable[[Rows], None], path: Path) -> None:  # fmt: skip
        self.widths, self.asof, self.build, self.emit, self.path = widths, asof, build, emit, path
        self._t: dict[str, list[np.ndarray]] = {k: [] for k in widths | asof}
        self._v: dict[str, list[np.ndarray]] = {k: [] for k in widths | asof}
        self._done = -1  # newest time emitted [ns]

    def push(self, entity: str, t: np.ndarray, v: np.ndarray) -> None:
        if len(t) == 0:
            return
        last = self._t[entity][-1][-1] if self._t[entity] else self._done
        if t[0] <= last or np.any(np.diff(t) <= 0):
            raise DataError(f"stream {entity} of {self.path} is out of time order; it was not "
                            "written by the console's recorder", path=str(self.path))  # fmt: skip
        self._t[entity].append(t)
        self._v[entity].append(v.reshape(len(t), (self.widths | self.asof)[entity]))
        if all(self._t[k] for k in self.widths) and all(self._t[k] for k in self.asof):
            self._drain(min(ts[-1][-1] for ts in self._t.values()))

    def _take(self, k: str, upto: int) -> tuple[np.ndarray, np.ndarray]:
        """Everything of ``k`` up to ``upto``; the rest stays buffered."""
        t, v = np.concatenate(self._t[k]), np.concatenate(self._v[k])
        n = int(np.searchsorted(t, upto, side="right"))
        self._t[k], self._v[k] = ([t[n:]], [v[n:]]) if n < len(t) else ([], [])
        return t[:n], v[:n]

    def _drain(self, upto: int) -> None:
        t_out, v_out = None, {}
        for k in self.widths:
            t, v_out[k] = self._take(k, upto)
            if t_out is None:
                t_out = t
            elif not np.array_equal(t, t_out):
                raise DataError(f"stream {k} of {self.path} is not aligned with the other row "
                                "streams", path=str(self.path))  # fmt: skip
        assert t_out is not None
        for k in self.asof:
            t, v = self._take(k, upto)
            i = np.searchsorted(t, t_out, side="right") - 1
            if len(t_out) and i[0] < 0:
                raise DataError(f"stream {k} of {self.path} starts after the rows it qualifies",
                                path=str(self.path))  # fmt: skip
            v_out[k] = v[i]
            self._t[k].insert(0, t[-1:])  # the value in force goes on
            self._v[k].insert(0, v[-1:])
        if len(t_out):
            self._done = int(t_out[-1])
            self.emit(self.build(t_out, v_out))


@dataclass
class SessionFile:
    """What one pass over a recording gathered (besides the rows it emitted)."""

    path: Path
    """The recording."""
    info: SessionInfo | None = None
    """Its info document (None for format 1)."""
    holds: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    """Foothold chunks (t [ns], values (k, 8))."""
    texts: dict[str, list[tuple[int, str, str]]] = field(default_factory=dict)
    """Text entity -> (t [ns], level, text)."""

    def footholds(self) -> Footholds:
        """Every foothold in time order."""
        if not self.holds:
            z = np.zeros
            return Footholds(z(0, np.int64), z((0, 6)), z(0, np.int64), z(0, np.int64))
        t = np.concatenate([h[0] for h in self.holds])
        v = np.concatenate([h[1] for h in self.holds])
        o = np.argsort(t, kind="stable")
        t, v = t[o], v[o]
        return Footholds(t, v[:, :6], v[:, 6].astype(np.int64), v[:, 7].astype(np.int64))

    def text(self, entity: str) -> list[tuple[int, str, str]]:
        """(t [ns], level, text) of a text entity, in time order."""
        return sorted(self.texts.get(entity, []), key=lambda e: e[0])


def _chunks(path: Path) -> Iterator:
    if not path.is_file():
        raise DataError(f"recording {path} does not exist; pass a session .rrd", path=str(path))
    try:
        with warnings.catch_warnings():  # a recording cut by a killed console has no footer:
            warnings.filterwarnings("ignore", message="RRD file has no footer")  # expected
            stream = RrdReader(path).stream()
    except Exception as exc:  # the reader raises plain exceptions on non-recordings
        raise DataError(f"cannot read recording {path}: {exc}", path=str(path)) from exc
    try:
        yield from stream
    except Exception as exc:
        raise DataError(f"recording {path} is damaged: {exc}", path=str(path)) from exc


def _times(b: pa.RecordBatch) -> np.ndarray:
    return b.column(ep.TIMELINE).to_numpy().view(np.int64)  # duration[ns], no copy


def _scalars(b: pa.RecordBatch) -> np.ndarray:
    return b.column(_SCALARS).flatten().to_numpy(zero_copy_only=False)


def scan(path: str | Path, on_rows: Callable[[Rows], None]) -> SessionFile:
    """One pass over a recording: rows go to ``on_rows`` in time order as they are joined."""
    path = Path(path)
    out = SessionFile(path)
    join: _RowJoin | None = None
    for chunk in _chunks(path):
        ent = chunk.entity_path.lstrip("/")
        if chunk.is_static:
            if ent == ep.INFO:
                doc = chunk.to_record_batch().column(_DOC).to_pylist()[-1][0]
                out.info = SessionInfo.from_dict(json.loads(doc))
            continue
        if chunk.num_rows == 0:
            continue
        if join is None and ent in ep.ROW_WIDTHS | V1_WIDTHS | {ep.FLAGS: 0}:
            b = chunk.to_record_batch()
            width = len(_scalars(b)) // max(1, b.num_rows)
            v2 = ent in (ep.COP, ep.FLAGS) or (ent in ep.ROW_WIDTHS and width == 6)
            join = (_RowJoin(ep.ROW_WIDTHS, {ep.FLAGS: ep.FLAGS_WIDTH}, _v2_rows, on_rows, path)
                    if v2 else _RowJoin(V1_WIDTHS, {}, _v1_rows, on_rows, path))  # fmt: skip
        if join is not None and ent in join.widths | join.asof:
            b = chunk.to_record_batch()
            join.push(ent, _times(b), _scalars(b))
        elif ent == ep.FOOTHOLDS:
            b = chunk.to_record_batch()
            out.holds.append((_times(b), _scalars(b).reshape(-1, 8)))
        elif ent in _TEXTS:
            b = chunk.to_record_batch()
            lv = b.column(_LEVEL).to_pylist() if _LEVEL in b.schema.names else None
            for i, (t, txt) in enumerate(zip(_times(b), b.column(_TEXT).to_pylist(), strict=True)):
                level = str(lv[i][0]) if lv and lv[i] else "INFO"
                out.texts.setdefault(ent, []).append((int(t), level, str(txt[0])))
    if join is None:
        raise DataError(f"recording {path} lacks the session streams ({', '.join(ep.ROW_WIDTHS)}"
                        "); is it a session .rrd?", path=str(path))  # fmt: skip
    return out


def format_of(path: str | Path) -> int:
    """The recording format (1 or 2), from its first row-stream chunk (reads no further)."""
    for chunk in _chunks(Path(path)):
        ent = chunk.entity_path.lstrip("/")
        if chunk.is_static or chunk.num_rows == 0:
            continue
        if ent in (ep.COP, ep.FLAGS, ep.FOOTHOLDS):
            return 2
        if ent in V1_WIDTHS:
            b = chunk.to_record_batch()
            return 2 if ent in ep.ROW_WIDTHS and len(_scalars(b)) == 6 * b.num_rows else 1
    raise DataError(f"recording {path} lacks the session streams; is it a session .rrd?",
                    path=str(path))  # fmt: skip


def _configs(f: SessionFile, m: SessionMetrics) -> tuple[ControllerUse, ...]:
    uses = []
    for _, _, text in f.text(ep.CONFIG):
        head, _, rest = text.partition(": ")
        code = int(head.split()[1])
        controller, _, model = rest.partition(" ")
        uses.append(ControllerUse(code, controller, model, m.walking_by_config.get(code, 0.0)))
    return tuple(uses)


def summarize(path: str | Path) -> SessionSummary:
    """The session summary recomputed from a recording (equal to the live one)."""
    acc = MetricsAccumulator()
    f = scan(path, acc.add)
    acc.add_footholds(f.footholds())
    m = acc.result()
    if not f.holds:  # format 1 (or converted from it): no footholds, no distance
        m = _without_distance(m)
    info = f.info or SessionInfo(session=Path(path).stem, format=1)
    notes = tuple(Note(t * 1e-9, lv, txt) for t, lv, txt in f.text(ep.NOTES))
    return SessionSummary(info, m, _configs(f, m), notes)


def _without_distance(m: SessionMetrics) -> SessionMetrics:
    return replace(m, distance_m=float("nan"), mean_speed_mps=float("nan"))


def recompute_metrics(path: str | Path) -> SessionMetrics:
    """The session metrics recomputed from a recording (equal to the live ones)."""
    return summarize(path).metrics


@dataclass(frozen=True)
class SessionColumns:
    """A whole recording's rows in memory (tests and small files; use :func:`scan` else)."""

    rows: Rows
    """Every row."""
    footholds: Footholds
    """Every foothold."""
    events: tuple[str, ...]
    """Event texts in time order."""
    notes: tuple[Note, ...]
    """Notes and bookmarks in time order."""
    info: SessionInfo | None
    """The info document."""


def read_session(path: str | Path) -> SessionColumns:
    """Every row, foothold, event and note of a recording."""
    parts: list[Rows] = []
    f = scan(path, parts.append)
    return SessionColumns(
        rows=concat_rows(parts), footholds=f.footholds(),
        events=tuple(t for _, _, t in f.text(ep.EVENTS)),
        notes=tuple(Note(t * 1e-9, lv, txt) for t, lv, txt in f.text(ep.NOTES)), info=f.info,
    )  # fmt: skip
