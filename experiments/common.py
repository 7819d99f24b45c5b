"""What every experiment shares: options, the two stages (G per plant, then the runs), timing."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from core.errors import ConfigError
from experiments.executor import Executor, ExecutorSpec, open_executor
from experiments.gprep import GJob, g_tasks
from experiments.parallel import Task, TaskReport, cpu_seconds, run_tasks, write_json, write_text
from experiments.runs import RunSpec, run_walk
from sim.plant_names import DEFAULT_PLANT, PLANTS


@dataclass(frozen=True)
class EvalOptions:
    """Options of ``ddpc eval``."""

    out: Path
    """Output folder of this experiment [-]."""
    models: int = 5
    """Randomized models (seeds seed0 .. seed0+models-1) [-]."""
    seed0: int = 0
    """First model seed [-]."""
    workers: int | None = None
    """Worker processes (default: the available cores) [-]."""
    duration: float = 11.0
    """Length of each run [s] (the paper's 11 s maximum)."""
    resume: bool = True
    """Reuse raw results already in the output folder [-]."""
    quick: bool = False
    """Fewer cases (for a quick look and the tests) [-]."""
    quiet: bool = False
    """No progress lines [-]."""
    executor: str = "local"
    """Where the tasks run: "local" (spawned processes) or "dask" (docs/dask.md) [-]."""
    scheduler: str | None = None
    """Dask scheduler address (None with "dask": a LocalCluster on 127.0.0.1) [-]."""
    connect_timeout: float = 10.0
    """How long to wait for the Dask scheduler and its first worker [s]."""
    plant: str = DEFAULT_PLANT
    """The plant every G job and run walks on ("realistic" or "ideal") [-]."""

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ConfigError(f"--plant must be one of {', '.join(PLANTS)}, got {self.plant!r}",
                              field="plant")
        if self.models < 1:
            raise ConfigError(f"--models must be >= 1, got {self.models}", field="models")
        if not self.duration > 0:
            raise ConfigError(f"--duration must be > 0 s, got {self.duration}")
        self.executor_spec  # noqa: B018 - validates --executor/--scheduler/--workers now

    @property
    def seeds(self) -> list[int]:
        """The randomized model seeds."""
        return list(range(self.seed0, self.seed0 + self.models))

    @property
    def executor_spec(self) -> ExecutorSpec:
        """The executor of ``executor``, ``workers`` and ``scheduler``."""
        return ExecutorSpec(self.executor, self.workers, self.scheduler, self.connect_timeout)

    @property
    def data_root(self) -> str:
        """The experiment's data folder (collections and G snapshots)."""
        return str(self.out / "data")


def progress_printer(quiet: bool, stage: str) -> Callable[[TaskReport], None]:
    """Prints one line per finished task on stderr: done/total, failures, and a failed
    task's spec with its error."""
    t0 = time.perf_counter()

    def show(rep: TaskReport) -> None:
        if quiet and "error" not in rep.result:
            return
        r = rep.result
        held = (r.get("holdout") or {}).get("rms_xy")
        what = (f"FAILED ({r.get('error_type')}): {r['error']}\n    spec: "
                f"{json.dumps(rep.spec, default=str)}" if "error" in r else
                f"fell={r.get('fell')} walked={r.get('time_walked')}s" if "fell" in r else
                f"held-out rms_xy={held}" if "holdout" in r else
                f"{len(r['rows'])} combinations" if "rows" in r else "done")
        print(f"[{stage} {rep.done}/{rep.total}, {rep.failed} failed, "
              f"{time.perf_counter() - t0:6.1f}s] {rep.name}: {what}", file=sys.stderr,
              flush=True)
    return show


def stage(opts: EvalOptions, ex: Executor, tasks: list[Task], name: str) -> dict[str, dict]:
    """One stage of an experiment on ``ex``, with progress lines and resume."""
    return run_tasks(tasks, opts.out / "raw", opts.workers, opts.resume,
                     progress_printer(opts.quiet, name), executor=ex)


def log(opts: EvalOptions) -> Callable[[str], None]:
    """Prints a line on stderr unless ``quiet``."""
    return lambda line: None if opts.quiet else print(line, file=sys.stderr, flush=True)


PLANT_MARKER = "plant.txt"
"""File in an experiment's output folder naming the plant its raw results walked on."""


def check_folder(opts: EvalOptions) -> None:
    """Refuses an output folder whose results are another plant's; writes nothing.

    A folder with raw results and no marker holds results from before the plant switch
    (the ideal plant).

    Raises:
        ConfigError: the folder's raw results walked on another plant (and not ``--fresh``).
    """
    marker = opts.out / PLANT_MARKER
    if marker.is_file():
        held = marker.read_text().strip()
    else:
        held = "ideal" if any((opts.out / "raw").glob("*.json")) else opts.plant
    if opts.resume and held != opts.plant:
        raise ConfigError(f"{opts.out} holds results of the {held} plant, not the {opts.plant}"
                          " one: pass --fresh to redo them or --out for another folder",
                          folder=str(opts.out), plant=held)


def claim_folder(opts: EvalOptions) -> None:
    """Marks the output folder with the plant (after :func:`check_folder`), once the
    executor is open: a refused command (e.g. an unreachable scheduler) writes nothing."""
    check_folder(opts)
    opts.out.mkdir(parents=True, exist_ok=True)
    write_text(opts.out / PLANT_MARKER, opts.plant + "\n")


def on_plant(opts: EvalOptions, jobs: list[GJob], specs: list[RunSpec]):
    """The G jobs and runs on the options' plant."""
    return ([replace(j, plant=opts.plant) for j in jobs],
            [s.with_(plant=opts.plant) for s in specs])


def execute(opts: EvalOptions, jobs: list[GJob], specs: list[RunSpec]) -> dict:
    """Runs stage 1 (G jobs) then stage 2 (walks) in parallel, on the options' plant;
    returns the raw results.

    Returns:
        {"g": {key: summary}, "runs": [result...], "wall_s": {...}} (also in ``timing.json``).
    """
    check_folder(opts)
    jobs, specs = on_plant(opts, jobs, specs)
    t0 = time.perf_counter()
    with open_executor(opts.executor_spec, log(opts)) as ex:
        t_open = time.perf_counter()
        claim_folder(opts)
        g = stage(opts, ex, g_tasks(jobs), "G")
        t1 = time.perf_counter()
        runs = stage(opts, ex, [Task(s.run_id, run_walk, s) for s in specs], "run")
        t2 = time.perf_counter()
    wall = {"executor": opts.executor, "executor_start_s": round(t_open - t0, 1),
            "g_stage_s": round(t1 - t_open, 1), "run_stage_s": round(t2 - t1, 1),
            "total_s": round(t2 - t0, 1), "g_jobs": len(jobs), "runs": len(specs),
            "workers": opts.workers, "models": opts.models, "quick": opts.quick,
            "plant": opts.plant,
            # CPU the tasks run now used: with W workers, wall ~ cpu / W on unshared cores;
            # a longer wall means the cores were shared with other jobs
            "g_cpu_s": cpu_seconds(g.values()), "run_cpu_s": cpu_seconds(runs.values()),
            "load_average_end": round(os.getloadavg()[0], 2)}
    write_json(opts.out / "timing.json", wall)
    g_errors = [{"task": k, "error": f"G not built: {v['error']}"} for k, v in g.items()
                if "error" in v]
    return {"g": {k.removeprefix("g_"): v for k, v in g.items()},
            "runs": [*g_errors, *runs.values()], "wall_s": wall}
