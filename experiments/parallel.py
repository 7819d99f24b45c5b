"""Running many independent tasks on the available cores (multiprocessing, spawn).

Every finished task's result is written at once as raw JSON (atomically) into the output
folder, so an interrupted experiment keeps what it finished and ``resume`` skips it.
Workers run with one BLAS thread each (the machine's cores go to the simulations).
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.errors import ConfigError, DdpcError
from sim.atomic import write_text_atomic


def write_json(path: str | Path, obj: Any) -> Path:
    """Writes JSON atomically (temp file in the folder, fsync, rename)."""
    return write_text(path, json.dumps(obj, indent=1, allow_nan=False))


def write_text(path: str | Path, text: str) -> Path:
    """Writes text atomically (:func:`sim.atomic.write_text_atomic`)."""
    return write_text_atomic(path, text)


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(arg)`` whose JSON-able result goes to ``out``."""

    name: str
    """Unique name (file stem of its raw JSON) [-]."""
    fn: Callable[[Any], dict]
    """A module-level function (picklable for spawn) [-]."""
    arg: Any
    """Its argument (picklable) [-]."""


_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-count variables of the BLAS libraries numpy/scipy may load."""


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """Sets the BLAS thread variables to 1 while spawning workers, then restores them.

    A spawned worker reads them when it first imports numpy, which happens while unpickling
    its first function (before any pool initializer runs): setting them inside the worker is
    too late (measured: 2 OpenBLAS threads per worker on a 2-core machine).
    """
    old = {v: os.environ.get(v) for v in _BLAS_THREADS}
    os.environ.update(dict.fromkeys(_BLAS_THREADS, "1"))
    try:
        yield
    finally:
        for v, val in old.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


def _call(task: Task) -> tuple[str, dict]:
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        result = task.fn(task.arg)
    except DdpcError as exc:  # a run that cannot be done is a result, reported as such
        result = {"error": exc.message, "error_type": type(exc).__name__}
    except Exception as exc:  # a crashed run must not lose the others: report it
        result = {"error": f"{type(exc).__name__}: {exc}", "error_type": "crash",
                  "traceback": traceback.format_exc(limit=8)}
    result.setdefault("task", task.name)
    result.setdefault("task_wall_s", round(time.perf_counter() - t0, 3))
    result.setdefault("task_cpu_s", round(time.process_time() - c0, 3))  # this process only
    return task.name, result


def cpu_seconds(results: Iterable[dict]) -> float:
    """CPU time of the tasks run now (``task_cpu_s``; reused results are not counted) [s]."""
    return round(sum(r.get("task_cpu_s") or 0.0 for r in results if not r.get("reused")), 1)


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_tasks(tasks: Iterable[Task], raw_dir: str | Path, workers: int | None = None,
              resume: bool = True, progress: Callable[[str, dict, int, int], None] | None = None
              ) -> dict[str, dict]:
    """Runs tasks in ``workers`` spawned processes; returns name -> result.

    Args:
        tasks: The tasks (names must be unique).
        raw_dir: Folder of the raw per-task JSON files.
        workers: Processes (default: the available cores); 1 runs in this process.
        resume: Reuse results already in ``raw_dir``.
        progress: Called after each task with (name, result, done, total).
    """
    tasks = list(tasks)
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise ConfigError("task names must be unique", duplicates=len(names) - len(set(names)))
    raw = Path(raw_dir)
    results: dict[str, dict] = {}
    todo = []
    for t in tasks:
        f = raw / f"{t.name}.json"
        if resume and f.is_file():
            results[t.name] = {**json.loads(f.read_text()), "reused": True}  # not rewritten
        else:
            todo.append(t)
    n = workers or default_workers()
    total, done = len(tasks), len(results)

    def finish(name: str, result: dict) -> None:
        nonlocal done
        write_json(raw / f"{name}.json", _clean(result))
        results[name] = result
        done += 1
        if progress is not None:
            progress(name, result, done, total)

    if n <= 1 or len(todo) <= 1:
        for t in todo:
            finish(*_call(t))
    else:
        ctx = mp.get_context("spawn")
        with _one_blas_thread():
            pool = ctx.Pool(min(n, len(todo)))  # the workers start here, with the variables
        with pool:
            for name, result in pool.imap_unordered(_call, todo):
                finish(name, result)
    return {name: results[name] for name in names}


def _clean(obj: Any) -> Any:
    """NaN/inf as None so the JSON is strict."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
