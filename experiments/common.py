"""What every experiment shares: options, the two stages (G per plant, then the runs), timing."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from core.errors import ConfigError
from experiments.gprep import GJob, g_tasks
from experiments.parallel import Task, cpu_seconds, run_tasks, write_json
from experiments.runs import RunSpec, run_walk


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

    def __post_init__(self) -> None:
        if self.models < 1:
            raise ConfigError(f"--models must be >= 1, got {self.models}", field="models")
        if not self.duration > 0:
            raise ConfigError(f"--duration must be > 0 s, got {self.duration}")

    @property
    def seeds(self) -> list[int]:
        """The randomized model seeds."""
        return list(range(self.seed0, self.seed0 + self.models))

    @property
    def data_root(self) -> str:
        """The experiment's data folder (collections and G snapshots)."""
        return str(self.out / "data")


def _progress(quiet: bool, stage: str):
    t0 = time.perf_counter()

    def show(name: str, result: dict, done: int, total: int) -> None:
        if quiet:
            return
        held = (result.get("holdout") or {}).get("rms_xy")
        what = result.get("error") or (
            f"fell={result.get('fell')} walked={result.get('time_walked')}s"
            if "fell" in result else f"held-out rms_xy={held}")
        print(f"[{stage} {done}/{total} {time.perf_counter() - t0:6.1f}s] {name}: {what}",
              file=sys.stderr, flush=True)
    return show


def execute(opts: EvalOptions, jobs: list[GJob], specs: list[RunSpec]) -> dict:
    """Runs stage 1 (G jobs) then stage 2 (walks) in parallel; returns the raw results.

    Returns:
        {"g": {key: summary}, "runs": [result...], "wall_s": {...}} (also in ``timing.json``).
    """
    raw = opts.out / "raw"
    t0 = time.perf_counter()
    g = run_tasks(g_tasks(jobs), raw, opts.workers, opts.resume, _progress(opts.quiet, "G"))
    t1 = time.perf_counter()
    tasks = [Task(s.run_id, run_walk, s) for s in specs]
    runs = run_tasks(tasks, raw, opts.workers, opts.resume, _progress(opts.quiet, "run"))
    t2 = time.perf_counter()
    wall = {"g_stage_s": round(t1 - t0, 1), "run_stage_s": round(t2 - t1, 1),
            "total_s": round(t2 - t0, 1), "g_jobs": len(jobs), "runs": len(specs),
            "workers": opts.workers, "models": opts.models, "quick": opts.quick,
            # CPU the tasks run now used: with W workers, wall ~ cpu / W on unshared cores;
            # a longer wall means the cores were shared with other jobs
            "g_cpu_s": cpu_seconds(g.values()), "run_cpu_s": cpu_seconds(runs.values()),
            "load_average_end": round(os.getloadavg()[0], 2)}
    write_json(opts.out / "timing.json", wall)
    g_errors = [{"task": k, "error": f"G not built: {v['error']}"} for k, v in g.items()
                if "error" in v]
    return {"g": {k.removeprefix("g_"): v for k, v in g.items()},
            "runs": [*g_errors, *runs.values()], "wall_s": wall}
