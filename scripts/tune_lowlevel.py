"""Tuning walks of the low-level controller on the realistic plant: randomized models 100-149.

The low-level controller's gains and filters (``sim.plant_presets.REALISTIC_CONTROLLER``) are
chosen with this script on the tuning models only (seeds 100-149, which no experiment
reports): the nominal gait walks each model at each step length with ``--delay`` of
measurement delay added to every sensor's own latency, and the script prints the falls and
the tracking figures of a candidate (``--set FIELD=VALUE`` changes a field of the
controller, ``--set estimator.FIELD=VALUE`` one of its estimator).

Run (on a shared machine, nicely)::

    nice -n 10 .venv/bin/python scripts/tune_lowlevel.py --models 100-149 \
        --step-lengths 0.10,0.15 --delay 0.005 --workers 2 [--set Lambda=20 ...]

One JSON line per walk goes to ``--out`` (appended) and a summary to stdout.
"""

from __future__ import annotations

import argparse
import ast
import json
import multiprocessing as mp
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TUNING_SEEDS = range(100, 150)
"""The only randomized models a low-level tuning may look at."""


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    if not set(seeds) <= set(TUNING_SEEDS):
        raise argparse.ArgumentTypeError("tuning uses randomized models 100-149 only")
    return seeds


def _changes(pairs: list[str]) -> dict[str, dict]:
    out: dict[str, dict] = {"controller": {}, "estimator": {}}
    for pair in pairs:
        key, _, value = pair.partition("=")
        where, _, name = key.rpartition(".")
        out["estimator" if where == "estimator" else "controller"][name] = (
            ast.literal_eval(value))
    return out


def controller(changes: dict[str, dict]):
    """REALISTIC_CONTROLLER with the candidate's changes."""
    from sim.plant_presets import REALISTIC_CONTROLLER

    cfg = REALISTIC_CONTROLLER
    if changes["estimator"]:
        cfg = replace(cfg, estimator=replace(cfg.estimator, **changes["estimator"]))
    return replace(cfg, **changes["controller"])


def walk(job: tuple) -> dict:
    """One nominal walk of a tuning model on the realistic plant."""
    seed, length, delay, duration, changes, sensing_only = job
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.model import build_model
    from sim.plant_presets import realistic_options, realistic_sensing_only
    from sim.profile import load_profile
    from sim.randomize import ModelRandomization
    from sim.walk_session import SessionConfig, walk_session

    profile = load_profile("default")
    options = (realistic_sensing_only if sensing_only else realistic_options)(delay=delay)
    exo = SimulatedExoskeleton(
        build_model(profile, ModelRandomization(seed)), controller_model=build_model(profile),
        config=ExoConfig(step_length=length), plant_options=options,
        controller_config=controller(changes))
    t0 = time.process_time()
    m = walk_session(exo, SessionConfig(duration=duration))
    return {"seed": seed, "step_length": length, "delay": delay, **m.as_dict(),
            "cpu_s": round(time.process_time() - t0, 2)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", type=_seeds, default=list(TUNING_SEEDS))
    p.add_argument("--step-lengths", default="0.10,0.15")
    p.add_argument("--delay", type=float, default=0.005, help="added measurement delay [s]")
    p.add_argument("--duration", type=float, default=11.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--sensing-only", action="store_true",
                   help="without the actuation and contact realism (realistic_sensing_only:"
                   " the realistic preset of before the mechanics went in)")
    p.add_argument("--mechanics", action="store_true",
                   help="accepted for old command lines: the mechanics are in the preset")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    p.add_argument("--out", type=Path, default=None, help="append one JSON line per walk")
    args = p.parse_args(argv)
    changes = _changes(args.set)
    controller(changes)  # a bad field fails here, before any walk
    jobs = [(s, float(x), args.delay, args.duration, changes, args.sensing_only)
            for s in args.models for x in args.step_lengths.split(",")]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = []
        for r in pool.imap_unordered(walk, jobs):
            rows.append(r)
            if args.out is not None:
                with args.out.open("a") as f:
                    f.write(json.dumps({**r, "changes": changes}) + "\n")
            if r["fell"]:
                print(f"  fell: model {r['seed']} step {r['step_length']} at "
                      f"{r['time_walked']:.2f} s", flush=True)
    falls = [r for r in rows if r["fell"]]
    te = [r["tracking_error"] for r in rows if not r["fell"]]
    err = [abs(r["step_length_mean"] - r["step_length"]) for r in rows if not r["fell"]]
    print(json.dumps({
        "changes": changes, "walks": len(rows), "falls": len(falls),
        "fell": sorted((r["seed"], r["step_length"]) for r in falls),
        "tracking_error_median": statistics.median(te) if te else None,
        "tracking_error_max": max(te) if te else None,
        "step_error_max_mm": 1e3 * max(err) if err else None,
        "cpu_s": round(sum(r["cpu_s"] for r in rows), 1),
        "wall_s": round(time.perf_counter() - t0, 1), "load_avg": os.getloadavg()[0]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
