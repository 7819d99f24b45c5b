"""``ddpc eval``: the paper's experiments, in parallel on the available cores."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ddpc import argtypes as at
from sim.plant_names import add_plant_argument

HELP = "run the paper's experiments (tracking, speeds, push, payload, limits): tables + figures"

EXPERIMENTS = {
    "tracking": "experiments.exp_tracking",
    "speeds": "experiments.exp_speeds",
    "push": "experiments.exp_push",
    "payload": "experiments.exp_payload",
    "limits": "experiments.exp_limits",
}
"""Experiment name -> module exposing ``run(EvalOptions) -> dict``."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", choices=sorted(EXPERIMENTS), help="which experiment")
    p.add_argument("--models", type=at.count(1), default=5, help="randomized models (paper: 50)")
    add_plant_argument(p)
    p.add_argument("--seed0", type=at.count(0), default=0, help="first model seed")
    p.add_argument("--workers", type=at.count(1), default=None,
                   help="processes (default: all cores)")
    p.add_argument("--duration", type=at.positive(), default=None,
                   help="run length [s] (default 11; push 20; payload 10)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default <data>/eval/<experiment>)")
    p.add_argument("--fresh", action="store_true", help="ignore raw results already there")
    p.add_argument("--quick", action="store_true", help="fewer cases (a quick look)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_executor_arguments(p)


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """--executor, --scheduler, --connect-timeout (shared with ``ddpc tune``)."""
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="where the tasks run: local processes (default) or a Dask cluster "
                        "(docs/dask.md)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (default with --executor "
                        "dask: a LocalCluster of --workers processes on 127.0.0.1)")
    p.add_argument("--connect-timeout", type=at.positive(), default=10.0, metavar="S",
                   help="wait this long for the scheduler and its first worker [s]")


DEFAULT_DURATION = {"push": 45.0, "payload": 10.0}
"""Run lengths that differ from the paper's 11 s maximum [s]. ``push``: the paper's growing
push (5 N + 3 N every 3 s) goes on to 47 N; the paper's 20 s (23 N) never made the nominal
gait fall; on the realistic plant tuning models 100-103 fell under that same push at 38, 41,
53 and 56 N (``scripts/push_threshold.py``; docs/eval/README.md), so 47 N separates them."""


def run(args: argparse.Namespace) -> int:
    import importlib

    from experiments.common import EvalOptions
    from store.folder import default_root

    out = args.out or default_root() / "eval" / args.experiment
    duration = args.duration or DEFAULT_DURATION.get(args.experiment, 11.0)
    opts = EvalOptions(out=out, models=args.models, seed0=args.seed0, workers=args.workers,
                       duration=duration, resume=not args.fresh, quick=args.quick,
                       quiet=args.quiet, executor=args.executor, scheduler=args.scheduler,
                       connect_timeout=args.connect_timeout, plant=args.plant)
    t0 = time.perf_counter()
    result = importlib.import_module(EXPERIMENTS[args.experiment]).run(opts)
    tables = sorted(p.name for p in out.glob("*.md"))
    figures = sorted(p.name for p in out.glob("*.png"))
    for name in tables:
        print((out / name).read_text())
    for line in result.get("errors", []):
        print(f"run failed: {line}")
    print(json.dumps({"experiment": args.experiment, "plant": args.plant, "out": str(out),
                      "tables": tables,
                      "figures": figures, "wall_s": round(time.perf_counter() - t0, 1),
                      "stages": result.get("wall_s")}))
    return 0
