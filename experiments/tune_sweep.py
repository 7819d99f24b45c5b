"""``ddpc tune`` on an executor: the grid of :mod:`experiments.tuning` split into tasks.

One task per (dt, T_ini, N) with every T and every predictor: each task runs
:func:`~experiments.tuning.grid_search` on its sub-grid, so every combination is fitted
exactly as in one serial search (the held-out part depends on dt, the episode count and the
largest T only, the same in every task). The workers read the episode files themselves (the
task carries their paths); the rows are put back in the serial order before ranking, so the
table is the serial one.
"""

from __future__ import annotations

import itertools
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path

from experiments.executor import Executor
from experiments.parallel import Task, TaskReport, run_tasks
from experiments.tuning import TuneGrid, TuneRow, grid_search


@dataclass(frozen=True)
class TuneJob:
    """A sub-grid to fit on the episodes at ``paths``."""

    paths: tuple[str, ...]
    """Episode files (read by the worker: shared storage on a cluster) [-]."""
    grid: TuneGrid
    """One dt, T_ini and N; every T of the full grid [-]."""
    score: str
    """The ranking error [-]."""


def tune_job(job: TuneJob) -> dict:
    """Runs in a worker: reads the episodes and fits the sub-grid."""
    from sim.dataset import read_dataset

    loaded = [(p, read_dataset(p)) for p in job.paths]
    return {"rows": [r.as_dict() for r in grid_search(loaded, job.grid, job.score)]}


def _row(d: dict) -> TuneRow:
    """Inverse of :meth:`TuneRow.as_dict` (None: inf for the score, NaN otherwise)."""
    vals = {f.name: d[f.name] for f in fields(TuneRow)}
    for k, v in vals.items():
        if v is None:
            vals[k] = math.inf if k == "score" else math.nan
    return TuneRow(**vals)


def tune_tasks(paths: list[str | Path], grid: TuneGrid, score: str) -> list[Task]:
    """The tasks of ``grid`` (named by their dt, T_ini and N)."""
    paths_t = tuple(str(p) for p in paths)
    return [Task(f"tune_dt{dt:g}_tini{ti}_N{n}", tune_job,
                 TuneJob(paths_t, replace(grid, dt=(dt,), t_ini=(ti,), N=(n,)), score))
            for dt, ti, n in itertools.product(grid.dt, grid.t_ini, grid.N)]


@dataclass(frozen=True)
class SweepResult:
    """The ranked rows and the tasks that failed."""

    rows: list[TuneRow]
    """Ranked by score (failures last), as :func:`grid_search` ranks them [-]."""
    failed: dict[str, str]
    """Task name -> error (its combinations are missing from ``rows``) [-]."""


def run_grid(paths: list[str | Path], grid: TuneGrid, score: str, executor: Executor,
             raw_dir: str | Path | None = None,
             progress: Callable[[TaskReport], None] | None = None) -> SweepResult:
    """Fits every combination on ``executor``; the ranking :func:`grid_search` gives.

    Args:
        raw_dir: Keep each task's result here and reuse it (None: a temporary folder).
    """
    tasks = tune_tasks(paths, grid, score)
    with tempfile.TemporaryDirectory(prefix="ddpc-tune-") as tmp:
        res = run_tasks(tasks, raw_dir or tmp, resume=raw_dir is not None,
                        progress=progress, executor=executor)
    rows = [_row(d) for r in res.values() if "error" not in r for d in r["rows"]]
    order = {k: {v: i for i, v in enumerate(getattr(grid, k))}
             for k in ("dt", "predictors", "T", "t_ini", "N")}
    rows.sort(key=lambda r: (order["dt"][r.dt], order["predictors"][r.predictor],
                             order["T"][r.T], order["t_ini"][r.t_ini],
                             order["N"][r.N]))  # the serial order, then the same stable sort
    failed = {k: r["error"] for k, r in res.items() if "error" in r}
    return SweepResult(sorted(rows, key=lambda r: (r.score, r.dt, r.T)), failed)
