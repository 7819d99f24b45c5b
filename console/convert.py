"""A format 1 recording (every 1 kHz state, one small chunk per stream and batch) rewritten as
a lean one, so the viewer can open a whole session: one streaming pass, bounded memory.

Rerun's viewer pays per chunk; a 60-minute format 1 session holds about a million of them.
:func:`to_lean` keeps the rows the lean recorder would have kept (the 20 ms grid plus every
change of mode, stance, step and faults), sends them in chunks of :data:`CHUNK_ROWS`, and
copies the events. Format 1 holds no footholds and no 3D scene: those stay empty.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rerun as rr

from console.lean import Rows
from console.record_columns import concat_rows, send_rows
from console.replay import scan
from console.summary import SessionInfo
from layouts import paths as ep

CHUNK_ROWS = 4096
"""Rows per chunk of the converted streams (the viewer's own compaction target)."""


def _lean(rows: Rows, prev: tuple[int, np.ndarray] | None) -> np.ndarray:
    """Indices of the rows the lean recorder keeps (grid slot openers and changes)."""
    slot = rows.t_ns // round(ep.ROW_PERIOD_S * 1e9)
    p_slot = slot[0] - 1 if prev is None else prev[0] // round(ep.ROW_PERIOD_S * 1e9)
    p_flags = rows.flags[0] - 1 if prev is None else prev[1]
    new_slot = slot != np.r_[p_slot, slot[:-1]]
    changed = np.any(rows.flags != np.vstack([p_flags[None], rows.flags[:-1]]), axis=1)
    return np.flatnonzero(new_slot | changed)


def to_lean(src: str | Path, dst: str | Path) -> Path:
    """Writes the lean form of recording ``src`` to ``dst``."""
    src, dst = Path(src), Path(dst)
    rec = rr.RecordingStream(ep.APP_ID, recording_id=f"{src.stem}-lean")
    rec.set_sinks(rr.FileSink(str(dst)))
    info = SessionInfo(session=src.stem, format=ep.FORMAT, extra={"converted_from": str(src)})
    rec.log(ep.INFO, rr.TextDocument(json.dumps(info.as_dict())), static=True)
    state: dict = {"prev": None, "flags": None, "parts": [], "n": 0, "tail": None}

    def emit(rows: Rows) -> None:
        keep = _lean(rows, state["prev"])
        n = len(rows) - 1  # the session's last row closes it, as the recorder's finish() does
        state["tail"] = None if keep[-1] == n else Rows(
            rows.t_ns[n:], rows.eta[n:], rows.ref[n:], rows.mu[n:], rows.flags[n:])
        state["prev"] = (int(rows.t_ns[-1]), rows.flags[-1].copy())
        kept = Rows(rows.t_ns[keep], rows.eta[keep], rows.ref[keep], rows.mu[keep],
                    rows.flags[keep])  # fmt: skip
        state["parts"].append(kept)
        state["n"] += len(kept)
        if state["n"] >= CHUNK_ROWS:
            flush()

    def flush() -> None:
        if state["n"]:
            state["flags"] = send_rows(rec, [concat_rows(state["parts"])], [], state["flags"])
        state["parts"], state["n"] = [], 0

    f = scan(src, emit)
    if state["tail"] is not None:
        state["parts"].append(state["tail"])
        state["n"] += 1
    flush()
    for entity in (ep.EVENTS, ep.NOTES):
        for t, level, text in f.text(entity):
            rec.set_time(ep.TIMELINE, duration=np.timedelta64(t, "ns"))
            rec.log(entity, rr.TextLog(text, level=level))
    rec.flush(timeout_sec=30.0)
    rec.disconnect()
    return dst
