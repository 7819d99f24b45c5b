"""``ddpc tune``: the grid search of section IV-A over dt, T, T_ini and N."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ddpc import argtypes as at
from ddpc.cmd_eval import add_executor_arguments

HELP = "grid search over dt, T, T_ini, N scored by held-out N-step prediction error"


int_list = at.number_list(at.count(1))
"""Parses "5,10,20" (argparse type; integers >= 1)."""
dt_list = at.number_list(at.positive())
"""Parses "0.01,0.02" (argparse type; finite numbers > 0)."""


def name_list(text: str) -> tuple[str, ...]:
    """Parses "pinv,causal" into known predictor names (argparse type)."""
    from ddpc.cmd_fit import PREDICTORS

    names = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [n for n in names if n not in PREDICTORS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"unknown predictor(s) {bad or text!r}; use "
                                         f"{','.join(PREDICTORS)}")
    return names


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("datasets", nargs="+", help="episode files, folders or collection names")
    p.add_argument("--dt", type=dt_list, default=(0.01, 0.02, 0.03), help="dt values [s]")
    p.add_argument("--T", type=int_list, default=(400, 600), help="T values [samples]")
    p.add_argument("--t-ini", type=int_list, default=(5, 10), help="T_ini values [samples]")
    p.add_argument("--horizon", type=int_list, default=(10, 20), help="N values [samples]")
    p.add_argument("--ridge", type=at.nonnegative, default=1e-4, help="relative ridge [-]")
    p.add_argument("--predictor", type=name_list, default=("pinv",),
                   help="predictors to compare, e.g. pinv,causal,iv (default pinv; see "
                        "`ddpc fit --help`)")
    p.add_argument("--score", choices=("rms_xy", "rms", "final_rms"), default="rms_xy",
                   help="held-out error to rank by (default rms_xy: z is not tracked)")
    p.add_argument("--top", type=at.count(1), default=20, help="rows of the printed table")
    p.add_argument("--json", type=Path, default=None, help="write every result here")
    p.add_argument("--data", type=Path, default=None, help="data folder")
    p.add_argument("--workers", type=at.count(1), default=None,
                   help="processes (default: 1 with --executor local, all cores with dask)")
    p.add_argument("--raw", type=Path, default=None,
                   help="keep each task's result in this folder and reuse it (resume)")
    add_executor_arguments(p)


def run(args: argparse.Namespace) -> int:
    from experiments.common import progress_printer
    from experiments.executor import ExecutorSpec, open_executor
    from experiments.tune_sweep import run_grid
    from experiments.tuning import TuneGrid, format_table
    from store.folder import DataStore

    loaded = DataStore(args.data).load_episodes(args.datasets)
    grid = TuneGrid(tuple(args.dt), tuple(args.T), tuple(args.t_ini), tuple(args.horizon),
                    args.ridge, tuple(args.predictor))
    workers = args.workers or (1 if args.executor == "local" else None)
    spec = ExecutorSpec(args.executor, workers, args.scheduler, args.connect_timeout)
    with open_executor(spec, lambda line: print(line, file=sys.stderr, flush=True)) as ex:
        sweep = run_grid([p for p, _ in loaded], grid, args.score, ex, args.raw,
                         progress_printer(False, "tune"))
    rows = sweep.rows
    print(format_table(rows[: args.top], args.score))
    for name, error in sweep.failed.items():
        print(f"task failed: {name}: {error}")
    bad = [r for r in rows if r.error]
    if bad:
        print(f"{len(bad)} combinations could not be fitted (see --json for the reasons)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([r.as_dict() for r in rows], indent=1))
    return 0 if any(not r.error for r in rows) and not sweep.failed else 2
