"""Reading a session's .rrd back: its columns and its metrics, recomputed offline.

Uses ``rerun.chunk.RrdReader`` (``rerun.dataframe`` is gone in rerun-sdk 0.41). The values
round-trip exactly, so :func:`recompute_metrics` gives the live session's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader

from console.metrics import MetricsAccumulator, SessionMetrics
from core.errors import DataError
from layouts import paths as ep

_SCALARS = "Scalars:scalars"
_TEXT = "TextLog:text"


@dataclass(frozen=True)
class SessionColumns:
    """The per-sample streams of a recording, aligned on the state samples."""

    t: np.ndarray
    """(n,) device time [s] (nanosecond resolution)."""
    eta: np.ndarray
    """(n, 6) CoM relative to left and right foot [m]."""
    eta_ref: np.ndarray
    """(n, 6) planned eta at the same times [m] (NaN where none)."""
    mu: np.ndarray
    """(n, 4) CoP relative to left and right foot [m]."""
    com: np.ndarray
    """(n, 3) CoM in the world [m]."""
    mode: np.ndarray
    """(n,) mode codes."""
    faults: np.ndarray
    """(n,) fault bits."""
    step_index: np.ndarray
    """(n,) stance switch counters."""
    events: tuple[str, ...]
    """Event texts in time order."""


def _read_entities(path: Path) -> dict[str, list[pa.RecordBatch]]:
    if not path.is_file():
        raise DataError(f"recording {path} does not exist; pass a session .rrd", path=str(path))
    try:
        reader = RrdReader(path)
        stream = reader.stream()
    except Exception as exc:  # the reader raises plain exceptions on corrupt files
        raise DataError(f"cannot read recording {path}: {exc}", path=str(path)) from exc
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in stream:
        if chunk.is_static or chunk.num_rows == 0:
            continue
        out.setdefault(chunk.entity_path.lstrip("/"), []).append(chunk.to_record_batch())
    return out


def _column(batches: list[pa.RecordBatch], width: int) -> tuple[np.ndarray, np.ndarray]:
    """(time ns, values (n, width)) of a scalar entity, sorted by time."""
    ts, vals = [], []
    for b in batches:
        ts.append(pc.cast(b.column(ep.TIMELINE), pa.int64()).to_numpy())
        flat = pc.list_flatten(b.column(_SCALARS)).to_numpy(zero_copy_only=False)
        vals.append(flat.reshape(-1, width))
    t = np.concatenate(ts)
    v = np.concatenate(vals)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def read_session(path: str | Path) -> SessionColumns:
    """The state streams of a session recording (raises DataError when they are missing)."""
    ents = _read_entities(Path(path))
    need = {
        ep.COM_LEFT: 3, ep.COM_RIGHT: 3, ep.REF_COM_LEFT: 3, ep.REF_COM_RIGHT: 3,
        ep.COP_LEFT: 2, ep.COP_RIGHT: 2, ep.COM_WORLD: 3, ep.MODE: 1, ep.FAULTS: 1, ep.STEP: 1,
    }  # fmt: skip
    missing = [k for k in need if k not in ents]
    if missing:
        raise DataError(f"recording {path} lacks the streams {missing}; is it a session .rrd?")
    cols = {k: _column(ents[k], w) for k, w in need.items()}
    t_ns = cols[ep.COM_LEFT][0]
    for k, (tk, _) in cols.items():
        if not np.array_equal(tk, t_ns):
            raise DataError(f"stream {k} is not aligned with {ep.COM_LEFT} in {path}")
    events: list[tuple[int, str]] = []
    for b in ents.get(ep.EVENTS, []):
        tt = pc.cast(b.column(ep.TIMELINE), pa.int64()).to_pylist()
        events.extend(zip(tt, (str(x[0]) for x in b.column(_TEXT).to_pylist()), strict=True))
    events.sort(key=lambda e: e[0])
    v = {k: c[1] for k, c in cols.items()}
    return SessionColumns(
        t=t_ns / 1e9,
        eta=np.hstack([v[ep.COM_LEFT], v[ep.COM_RIGHT]]),
        eta_ref=np.hstack([v[ep.REF_COM_LEFT], v[ep.REF_COM_RIGHT]]),
        mu=np.hstack([v[ep.COP_LEFT], v[ep.COP_RIGHT]]),
        com=v[ep.COM_WORLD],
        mode=v[ep.MODE][:, 0].astype(np.int64),
        faults=v[ep.FAULTS][:, 0].astype(np.int64),
        step_index=v[ep.STEP][:, 0].astype(np.int64),
        events=tuple(e[1] for e in events),
    )


def recompute_metrics(path: str | Path) -> SessionMetrics:
    """The session metrics recomputed from a recording (equal to the live ones)."""
    s = read_session(path)
    acc = MetricsAccumulator()
    acc.add_batch(s.t, s.eta, s.eta_ref, s.com[:, 0], s.mode, s.faults, s.step_index)
    return acc.result()
