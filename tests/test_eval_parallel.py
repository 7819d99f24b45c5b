"""The worker pool of the experiments: spawned workers start with one BLAS thread each."""

from __future__ import annotations

import os
import sys

import pytest

from experiments.parallel import Task, run_tasks


def _probe(_: int) -> dict:
    """Runs in a worker: its BLAS variable and its thread count (numpy already imported)."""
    import numpy as np

    a = np.ones((300, 300))
    a @ a  # a product large enough for OpenBLAS to use its threads if it has any
    with open("/proc/self/status") as f:
        threads = next(int(line.split()[1]) for line in f if line.startswith("Threads:"))
    return {"env": os.environ.get("OPENBLAS_NUM_THREADS"), "threads": threads,
            "numpy_at_start": "numpy" in sys.modules}


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_workers_start_with_one_blas_thread_and_the_parent_env_is_restored(tmp_path,
                                                                           monkeypatch):
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(var, raising=False)  # (tests/conftest.py sets them for the suite)
    res = run_tasks([Task(f"p{i}", _probe, i) for i in range(2)], tmp_path, workers=2)
    # numpy is imported while the worker unpickles its first task, before any initializer:
    # only variables set when the process is spawned reach OpenBLAS (it then starts no
    # threads; with 2 cores it would start 1 more per worker otherwise).
    assert [r["env"] for r in res.values()] == ["1", "1"]
    assert [r["threads"] for r in res.values()] == [1, 1]
    assert not {"OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"} & set(os.environ)


def _spin(n: int) -> dict:
    """A task that uses some CPU."""
    return {"s": sum(i * i for i in range(n))}


def test_tasks_report_their_cpu_and_reused_results_are_not_counted(tmp_path):
    from experiments.parallel import cpu_seconds

    tasks = [Task("a", _spin, 200_000), Task("b", _spin, 10)]
    first = run_tasks(tasks, tmp_path, workers=1)
    assert first["a"]["s"] == sum(i * i for i in range(200_000))
    assert first["a"]["task_cpu_s"] > 0 and "reused" not in first["a"]
    again = run_tasks(tasks, tmp_path, workers=1)
    assert again["a"]["reused"] and again["a"]["task_cpu_s"] == first["a"]["task_cpu_s"]
    assert "reused" not in (tmp_path / "a.json").read_text()  # the flag is not written back
    assert cpu_seconds(again.values()) == 0.0
    assert cpu_seconds([{"task_cpu_s": 1.5}, {"task_cpu_s": 2.0, "reused": True}, {}]) == 1.5
