"""The lean recording's streams as Rerun columns: one ``send_columns`` call per stream.

:mod:`console.recorder` gathers a few seconds of reduced rows and hands them here; the
layout of each stream is :mod:`layouts.paths`.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from console.lean import Footholds, Rows, ViewRows
from layouts import paths as ep


def _index(t_ns: np.ndarray) -> list[rr.TimeColumn]:
    ns = np.asarray(t_ns, np.int64).astype("timedelta64[ns]")
    return [rr.TimeColumn(ep.TIMELINE, duration=ns)]


def _scalars(rec: rr.RecordingStream, path: str, t_ns: np.ndarray, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=_index(t_ns), columns=rr.Scalars.columns(scalars=values))


def concat_rows(parts: list[Rows]) -> Rows:
    """One :class:`Rows` of several, in order."""
    parts = [r for r in parts if len(r)]
    if not parts:
        return Rows.empty()
    return Rows(*(np.concatenate([getattr(r, f) for r in parts]) for f in
                  ("t_ns", "eta", "ref", "mu", "flags")))  # fmt: skip


def flag_rows(flags: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    """Indices of the rows whose flags differ from the row before (``prev``: the row before
    the first; None at the session's start) and of the last row."""
    before = np.vstack([flags[:1] - 1 if prev is None else prev[None], flags[:-1]])
    keep = np.any(flags != before, axis=1)
    keep[-1] = True
    return np.flatnonzero(keep)


def send_rows(rec: rr.RecordingStream, rows: list[Rows], holds: list[Footholds],
              prev_flags: np.ndarray | None) -> np.ndarray | None:  # fmt: skip
    """The row streams (CoM with its reference per foot, CoP), the flags where they change,
    and the footholds; returns the flags of the last row sent (the next ``prev_flags``)."""
    r = concat_rows(rows)
    if len(r):
        keep = flag_rows(r.flags, prev_flags)  # first, so replay knows them before the rows
        _scalars(rec, ep.FLAGS, r.t_ns[keep], r.flags[keep].astype(float))
        _scalars(rec, ep.COM_LEFT, r.t_ns, np.hstack([r.eta[:, :3], r.ref[:, :3]]))
        _scalars(rec, ep.COM_RIGHT, r.t_ns, np.hstack([r.eta[:, 3:], r.ref[:, 3:]]))
        _scalars(rec, ep.COP, r.t_ns, r.mu)
        prev_flags = r.flags[-1].copy()
    h = [x for x in holds if len(x)]
    if h:
        t = np.concatenate([x.t_ns for x in h])
        vals = np.hstack([
            np.concatenate([x.feet for x in h]),
            np.concatenate([x.mode for x in h])[:, None].astype(float),
            np.concatenate([x.epoch for x in h])[:, None].astype(float),
        ])  # fmt: skip
        _scalars(rec, ep.FOOTHOLDS, t, vals)
    return prev_flags


def send_view(rec: rr.RecordingStream, views: list[ViewRows]) -> None:
    """Joints and the 3D scene (CoM, CoP, feet, planned CoM path) on the view grid."""
    v = [x for x in views if len(x)]
    if not v:
        return
    t = np.concatenate([x.t_ns for x in v])
    n = len(t)
    _scalars(rec, ep.JOINTS, t, np.concatenate([x.q for x in v]))
    idx, w, ones = _index(t), ep.WORLD, np.ones(n, dtype=np.int64)
    for name, pts, per in (
        ("com", np.concatenate([x.com for x in v]), ones),
        ("cop", np.concatenate([x.cop for x in v]), ones),
        ("feet", np.concatenate([x.feet for x in v]).reshape(-1, 3), 2 * ones),
    ):
        rec.send_columns(f"{w}/{name}", indexes=idx,
                         columns=rr.Points3D.columns(positions=pts).partition(per))  # fmt: skip
    plans = [p if i % ep.PLAN_EVERY == 0 else None
             for i, p in enumerate(p for x in v for p in x.plans)]  # fmt: skip
    keep = np.array([i % ep.PLAN_EVERY == 0 for i in range(n)])
    strips = [p.astype(np.float32) for p in plans if p is not None]
    lengths = np.array([0 if p is None else 1 for p in plans], dtype=np.int64)[keep]
    if strips:
        cols = rr.LineStrips3D.columns(strips=strips).partition(lengths)
    else:  # no plan anywhere in this flush: clear the path
        cols = rr.LineStrips3D.columns(strips=np.zeros((0, 2, 3), np.float32)).partition(
            lengths)
    rec.send_columns(f"{w}/plan", indexes=_index(t[keep]), columns=cols)


def send_status(rec: rr.RecordingStream, status: list[tuple[int, float, int, int]]) -> None:
    """Planner health on the view grid: the largest solve time of each slot, the counters."""
    if not status:
        return
    a = np.array(status, dtype=float)
    t = a[:, 0].astype(np.int64)
    slot = t // round(ep.VIEW_PERIOD_S * 1e9)
    starts = np.flatnonzero(np.r_[True, slot[1:] != slot[:-1]])
    ends = np.r_[starts[1:], len(t)] - 1
    solve = np.maximum.reduceat(a[:, 1], starts)
    _scalars(rec, ep.SOLVE_MS, t[ends], solve)
    _scalars(rec, ep.PLANS, t[ends], a[ends][:, 2:4])
