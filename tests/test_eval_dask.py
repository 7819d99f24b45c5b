"""Sweeps on a Dask cluster: the local executor's results, lost workers, failures, refusals.

One loopback cluster (2 worker processes, one thread each) serves the module; the experiments
reach it through ``--scheduler`` like a remote one.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import threading
import time
from pathlib import Path

import pytest

from experiments.dask_executor import DaskExecutor, local_cluster
from experiments.executor import ExecutorSpec, Task
from experiments.parallel import run_tasks

TIMING = re.compile(r"(_ms(_|$)|wall|cpu|real_time|load_average|executor)")
"""Timing columns/keys: the only ones allowed to differ between executors."""


@pytest.fixture(scope="module")
def client():
    from experiments.executor import BLAS_THREADS

    ours = {v: os.environ.pop(v) for v in BLAS_THREADS if v in os.environ}
    try:  # (tests/conftest.py sets them): the workers must get them from local_cluster
        with local_cluster(2) as c:
            os.environ.update(ours)
            yield c
    finally:
        os.environ.update(ours)


@pytest.fixture
def healthy(client):
    """The cluster with its 2 workers back (a test may have killed one)."""
    client.wait_for_workers(2, timeout=600)  # a restarted worker takes minutes under load
    return client


def _untimed(obj, out: Path):
    """``obj`` without timing keys, with the output folder's path as <out>."""
    if isinstance(obj, dict):
        return {k: _untimed(v, out) for k, v in obj.items() if not TIMING.search(k)}
    if isinstance(obj, list):
        return [_untimed(v, out) for v in obj]
    if isinstance(obj, str):
        return obj.replace(str(out), "<out>")
    return obj


def _csv_cells(path: Path) -> list[dict]:
    import csv

    with open(path) as f:
        return [{k: v for k, v in row.items() if not TIMING.search(k)}
                for row in csv.DictReader(f)]


def _raw(out: Path) -> dict[str, dict]:
    return {p.stem: _untimed(json.loads(p.read_text()), out)
            for p in sorted((out / "raw").glob("*.json"))}


def _blas_env(_: int) -> dict:
    from experiments.executor import BLAS_THREADS

    return {v: os.environ.get(v) for v in BLAS_THREADS}


def test_dask_workers_start_with_one_blas_thread(tmp_path, healthy):
    res = run_tasks([Task(f"b{i}", _blas_env, i) for i in range(4)], tmp_path,
                    executor=DaskExecutor(healthy))
    assert [[r[v] for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")]
            for r in res.values()] == [["1", "1", "1"]] * 4


def test_push_sweep_gives_the_same_csv_and_raw_results_on_local_and_dask(tmp_path, healthy):
    from experiments import exp_push
    from experiments.common import EvalOptions

    addr = healthy.scheduler.address
    common = {"models": 2, "duration": 2.0, "quiet": True, "workers": 2}
    exp_push.run(EvalOptions(out=tmp_path / "local", **common))
    exp_push.run(EvalOptions(out=tmp_path / "dask", executor="dask", scheduler=addr, **common))
    local, dask = (_raw(tmp_path / k) for k in ("local", "dask"))
    assert len(local) == 4 and not any("error" in r for r in local.values())
    assert dask == local  # every metric of every run, bit for bit (JSON floats round-trip)
    cells = _csv_cells(tmp_path / "local" / "push.csv")
    assert len(cells) == 2 and cells == _csv_cells(tmp_path / "dask" / "push.csv")
    timing = json.loads((tmp_path / "dask" / "timing.json").read_text())
    assert timing["executor"] == "dask" and timing["runs"] == 4


@pytest.mark.slow
def test_tracking_with_g_jobs_gives_the_same_csv_and_g_on_local_and_dask(tmp_path, healthy):
    import numpy as np

    from experiments import exp_tracking
    from experiments.common import EvalOptions

    addr = healthy.scheduler.address
    common = {"models": 1, "duration": 3.0, "quick": True, "quiet": True, "workers": 2}
    exp_tracking.run(EvalOptions(out=tmp_path / "local", **common))
    exp_tracking.run(EvalOptions(out=tmp_path / "dask", executor="dask", scheduler=addr,
                                 **common))
    local, dask = (_raw(tmp_path / k) for k in ("local", "dask"))
    assert len(local) == 10 and not any("error" in r for r in local.values())
    assert dask == local
    assert _csv_cells(tmp_path / "dask" / "tracking.csv") == _csv_cells(
        tmp_path / "local" / "tracking.csv")
    g = [np.load(tmp_path / k / "data" / "models" / "seed0.npz")["G"] for k in ("local", "dask")]
    assert np.array_equal(g[0], g[1])  # the G a worker fitted and wrote is the same


def _slow_task(arg: tuple[str, int]) -> dict:
    """Marks its start (with its process id), sleeps, returns its number and process."""
    folder, i = arg
    Path(folder, f"start_{i}_{os.getpid()}_{time.time_ns()}").touch()
    time.sleep(1.0)
    return {"i": i, "pid": os.getpid()}


def test_a_worker_killed_mid_sweep_has_its_task_run_again_nothing_lost_no_duplicates(
        tmp_path, healthy):
    marks = tmp_path / "marks"
    marks.mkdir()
    killed: list[tuple[int, int]] = []

    def kill_the_first_to_start() -> None:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not killed:
            for m in marks.iterdir():
                _, i, pid, _ = m.name.split("_")
                killed.append((int(i), int(pid)))
                os.kill(int(pid), signal.SIGKILL)  # mid-task: it sleeps 1 s after the mark
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_the_first_to_start)
    killer.start()
    reports = []
    tasks = [Task(f"t{i}", _slow_task, (str(marks), i)) for i in range(6)]
    res = run_tasks(tasks, tmp_path / "raw", executor=DaskExecutor(healthy),
                    progress=reports.append)
    killer.join()
    assert killed, "no task started"
    (i_killed, pid_killed), = killed
    assert [res[f"t{i}"].get("i") for i in range(6)] == list(range(6))  # nothing lost
    assert res[f"t{i_killed}"]["pid"] != pid_killed  # run again, by another process
    starts = [m.name.split("_")[1] for m in marks.iterdir()]
    assert starts.count(str(i_killed)) >= 2  # it did start twice
    assert sorted(p.name for p in (tmp_path / "raw").iterdir()) == [f"t{i}.json"
                                                                   for i in range(6)]
    assert sorted(r.name for r in reports) == [f"t{i}" for i in range(6)]  # once each
    assert [r.done for r in reports] == list(range(1, 7)) and reports[-1].failed == 0


def _suicide(_: int) -> dict:
    """Kills the worker process it runs in (a crash no exception handler sees), after 3 s:
    a task queued behind it on that worker dies with it once, then runs on the other."""
    time.sleep(3.0)
    os.kill(os.getpid(), signal.SIGKILL)
    return {}


def _square(x: int) -> dict:
    return {"y": x * x}


def test_a_task_that_kills_every_worker_is_reported_with_its_spec_and_the_sweep_goes_on(
        tmp_path, healthy, capsys):
    from experiments.common import progress_printer

    def set_allowed(dask_scheduler, n):
        old, dask_scheduler.allowed_failures = dask_scheduler.allowed_failures, n
        return old

    old = healthy.run_on_scheduler(set_allowed, n=1)  # give up after two lost workers
    try:
        tasks = [Task("bad", _suicide, 7)] + [Task(f"ok{i}", _square, i) for i in range(3)]
        res = run_tasks(tasks, tmp_path, executor=DaskExecutor(healthy),
                        progress=progress_printer(True, "run"))
    finally:
        healthy.run_on_scheduler(set_allowed, n=old)
    assert [res[f"ok{i}"]["y"] for i in range(3)] == [0, 1, 4]
    assert res["bad"]["error_type"] == "killed_worker" and "KilledWorker" in res["bad"]["error"]
    assert not (tmp_path / "bad.json").exists()  # not the task's result: a resume retries it
    assert sorted(p.name for p in tmp_path.glob("ok*.json")) == ["ok0.json", "ok1.json",
                                                                "ok2.json"]
    err = capsys.readouterr().err
    assert "1 failed" in err and "bad: FAILED (killed_worker)" in err and "spec: 7" in err


def test_tune_on_dask_ranks_the_grid_as_the_serial_search(tmp_path, healthy):
    import numpy as np

    from experiments.tune_sweep import run_grid
    from experiments.tuning import TuneGrid, grid_search
    from sim.dataset import write_dataset
    from tests.test_fit_math import _as_dataset, _episode, _lti

    sys = _lti(4)
    paths = []
    for s in (1, 2):
        d = _as_dataset(_episode(sys, 900, s))
        paths.append(write_dataset(tmp_path / f"ep{s}.npz", d.arrays, d.meta))
    loaded = [(p, _as_dataset(_episode(sys, 900, s))) for p, s in zip(paths, (1, 2),
                                                                       strict=True)]
    # T=1000 cannot be fitted (too few samples): failed rows are ranked too
    grid = TuneGrid(dt=(0.01, 0.02), T=(400, 600, 1000), t_ini=(1, 4), N=(5, 3), ridge=0.0)
    serial = [r.as_dict() for r in grid_search(loaded, grid)]
    sweep = run_grid(paths, grid, "rms_xy", DaskExecutor(healthy), tmp_path / "raw")
    assert not sweep.failed and len(serial) == 24
    assert [r.as_dict() for r in sweep.rows] == serial
    assert any(r["error"] for r in serial) and serial[0]["score"] < 1e-9
    assert len(list((tmp_path / "raw").glob("*.json"))) == 8  # one task per (dt, T_ini, N)
    assert np.isfinite(serial[0]["cond"])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("args, message", [
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:{port}", "--connect-timeout", "1"],
     "cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 1 s"),
    (["--executor", "dask", "--scheduler", "nonsense"], "is not HOST:PORT"),
    (["--executor", "dask", "--scheduler", "http://127.0.0.1:1"], "unknown protocol 'http'"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --executor dask"),
    (["--executor", "dask", "--workers", "0"], "--workers"),
    (["--executor", "dask", "--connect-timeout", "0"], "--connect-timeout"),
])
def test_a_bad_or_unreachable_scheduler_is_refused_with_exit_2_and_nothing_written(
        tmp_path, capsys, args, message):
    from ddpc.cli import main

    port = _free_port()
    out = tmp_path / "out"
    try:
        rc = main(["eval", "push", "--models", "1", "--out", str(out),
                   *[a.format(port=port) for a in args]])
    except SystemExit as exc:  # refused by argparse (the option's type)
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and message.format(port=port) in err and "Traceback" not in err
    assert not out.exists()


def test_tune_refuses_an_unreachable_scheduler_with_exit_2(tmp_path, capsys):
    from ddpc.cli import main
    from sim.dataset import write_dataset
    from tests.test_fit_math import _as_dataset, _episode, _lti

    d = _as_dataset(_episode(_lti(4), 300, 1))
    path = write_dataset(tmp_path / "ep.npz", d.arrays, d.meta)
    port = _free_port()
    rc = main(["tune", str(path), "--executor", "dask", "--scheduler", f"127.0.0.1:{port}",
               "--connect-timeout", "1"])
    assert rc == 2 and "cannot reach the Dask scheduler" in capsys.readouterr().err


def test_executor_spec_defaults_to_the_local_executor():
    assert ExecutorSpec().kind == "local" and ExecutorSpec().scheduler is None


def _pgroup_alive(pgid: int) -> list[int]:
    import psutil

    alive = []
    for p in psutil.process_iter(["pid"]):
        try:
            if os.getpgid(p.pid) == pgid and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p.pid)
        except (ProcessLookupError, psutil.Error):
            continue
    return alive


@pytest.mark.slow  # two whole commands, each with its own cluster (13 min at load average 30)
def test_a_killed_dask_command_resumes_where_it_stopped(tmp_path):
    """``ddpc eval push`` on its own LocalCluster, killed (the whole process group) once a
    run is saved; the same command again reuses the saved runs and adds the others."""
    import subprocess
    import sys

    out = tmp_path / "push"
    cmd = [sys.executable, "-m", "ddpc", "eval", "push", "--models", "2", "--duration", "2",
           "--executor", "dask", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    raw = out / "raw"
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None and not list(raw.glob("*.json")):
        time.sleep(0.05)
    assert proc.poll() is None, f"finished before it could be killed: {proc.stderr.read()}"
    os.killpg(proc.pid, signal.SIGKILL)  # the command, its scheduler and its workers
    proc.wait()
    proc.stderr.close()
    saved = {p.name: p.stat().st_mtime_ns for p in raw.glob("*.json")}
    assert 1 <= len(saved) < 4
    deadline = time.monotonic() + 60
    while _pgroup_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _pgroup_alive(proc.pid)  # no orphaned worker left running
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr
    after = {p.name: p.stat().st_mtime_ns for p in raw.glob("*.json")}
    assert sorted(after) == sorted(f"{c}_seed{s}.json" for c in ("nominal", "ddpc")
                                   for s in (0, 1))
    assert {k: after[k] for k in saved} == saved  # reused, not run or written again
    lines = [ln for ln in again.stderr.splitlines() if ln.startswith("[run ")]
    assert len(lines) == 4 - len(saved)  # only the missing runs ran
    assert lines[-1].startswith("[run 4/4, 0 failed")
    cells = _csv_cells(out / "push.csv")
    assert [c["models"] for c in cells] == ["2", "2"]


@pytest.mark.parametrize("preds", [("pinv",), ("pinv", "causal")])
def test_tune_cli_on_the_local_executor_ranks_as_the_serial_search_and_resumes(tmp_path,
                                                                                capsys, preds):
    from ddpc.cli import main
    from experiments.tuning import TuneGrid, format_table, grid_search
    from sim.dataset import write_dataset
    from tests.test_fit_math import _as_dataset, _episode, _lti

    sys_ = _lti(4)
    paths = []
    for s in (1, 2):
        d = _as_dataset(_episode(sys_, 900, s))
        paths.append(write_dataset(tmp_path / f"ep{s}.npz", d.arrays, d.meta))
    argv = ["tune", *map(str, paths), "--dt", "0.01", "--T", "400,600", "--t-ini", "1,4",
            "--horizon", "5", "--ridge", "0", "--raw", str(tmp_path / "raw"),
            "--predictor", ",".join(preds)]
    assert main(argv) == 0
    first = capsys.readouterr()
    serial = grid_search([(p, _as_dataset(_episode(sys_, 900, s)))
                          for p, s in zip(paths, (1, 2), strict=True)],
                         TuneGrid((0.01,), (400, 600), (1, 4), (5,), 0.0, preds))
    assert {r.predictor for r in serial} == set(preds)
    assert format_table(serial, "rms_xy") in first.out
    assert "[tune 2/2, 0 failed" in first.err
    assert main(argv) == 0  # again: both tasks reused, the same table
    again = capsys.readouterr()
    assert format_table(serial, "rms_xy") in again.out and "[tune" not in again.err
