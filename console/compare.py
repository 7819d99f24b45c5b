"""Two (or more) sessions on one time axis: a comparison recording for the Rerun viewer.

Rerun shows one recording per view, so :func:`write_comparison` streams each session's rows
(:func:`console.replay.scan`) into one new recording, run ``A`` under ``A/...``, run ``B``
under ``B/...``, on the :data:`~layouts.paths.WALK_TIMELINE` timeline: time since that run's
walk start (its first walking row), so the two walks start together. Per run it logs the CoM
and the CoP relative to the stance foot and the length of each step (the distance the feet
midpoint moved since the previous foothold); :func:`layouts.blueprints.compare_blueprint`
overlays them.
"""

from __future__ import annotations

import json
import string
from pathlib import Path

import numpy as np
import rerun as rr

from console.lean import Rows
from console.metrics import WALKING
from console.replay import scan, summarize
from console.summary import SessionSummary
from core.errors import ConfigError
from layouts import paths as ep

RUN_COLORS = ([(217, 72, 43), (227, 155, 26), (138, 63, 209)],
              [(43, 108, 217), (43, 163, 107), (102, 102, 102)])  # fmt: skip
"""Line colours of run A (warm) and run B (cool); later runs reuse them."""


def run_names(n: int) -> list[str]:
    """``A``, ``B``, ... for ``n`` runs."""
    if not 2 <= n <= 6:
        raise ConfigError(f"compare 2 to 6 recordings, got {n}")
    return list(string.ascii_uppercase[:n])


def _stance(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    right = rows.flags[:, 1] == 1
    com = np.where(right[:, None], rows.eta[:, 3:], rows.eta[:, :3])
    cop = np.where(right[:, None], rows.mu[:, 2:], rows.mu[:, :2])
    return com, cop


def _send(rec: rr.RecordingStream, path: str, t_ns: np.ndarray, v: np.ndarray) -> None:
    idx = [rr.TimeColumn(ep.WALK_TIMELINE, duration=t_ns.astype("timedelta64[ns]"))]
    rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=v))


def _log_run(rec: rr.RecordingStream, name: str, path: Path, s: SessionSummary, i: int) -> None:
    t0 = round((s.metrics.walk_start_s or 0.0) * 1e9)
    colors = RUN_COLORS[i % 2]
    who = f"{name}: {s.info.session}"
    rec.log(f"{name}/com", rr.SeriesLines(names=[f"{name} CoM {a}" for a in "xyz"],
                                          colors=colors), static=True)  # fmt: skip
    rec.log(f"{name}/cop", rr.SeriesLines(names=[f"{name} CoP {a}" for a in "xy"],
                                          colors=colors[:2]), static=True)  # fmt: skip
    rec.log(f"{name}/step_length", rr.SeriesPoints(names=[f"{name} step"], colors=colors[:1],
                                                   marker_sizes=[4.0]), static=True)  # fmt: skip
    rec.log(f"{name}/info", rr.TextDocument(json.dumps({"run": who, **s.as_dict()}, indent=1)),
            static=True)  # fmt: skip

    def emit(rows: Rows) -> None:
        com, cop = _stance(rows)
        t = rows.t_ns - t0
        _send(rec, f"{name}/com", t, com)
        _send(rec, f"{name}/cop", t, cop)

    f = scan(path, emit)
    h = f.footholds()
    mid = 0.5 * (h.feet[:, :2] + h.feet[:, 3:5])
    if len(h) > 1:
        step = np.hypot(*(mid[1:] - mid[:-1]).T)
        ok = np.isin(h.mode[:-1], WALKING) & (h.epoch[1:] == h.epoch[:-1]) & (step > 1e-4)
        if ok.any():
            _send(rec, f"{name}/step_length", h.t_ns[1:][ok] - t0, step[ok])


def write_comparison(files: list[Path], out: Path) -> tuple[Path, list[SessionSummary]]:
    """Writes the comparison recording of ``files`` (A, B, ...) to ``out``.

    Returns:
        ``out`` and the runs' summaries, in order.
    """
    names = run_names(len(files))
    summaries = [summarize(f) for f in files]
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(ep.APP_ID, recording_id="compare-" + "-".join(
        s.info.session for s in summaries))  # fmt: skip
    rec.set_sinks(rr.FileSink(str(out)))
    for i, (name, f, s) in enumerate(zip(names, files, summaries, strict=True)):
        _log_run(rec, name, Path(f), s, i)
    rec.flush(timeout_sec=30.0)
    rec.disconnect()
    return out, summaries
