"""The growing push that makes the nominal gait fall, on randomized models 100-149 only.

What the push experiment's schedule (``ddpc eval push``) is chosen with: the nominal gait at
0.13 m steps (1 s) on the default plant is pushed on the torso along -x by a staircase
(``--initial`` N, growing ``--increment`` N every ``--period`` s, from t = 0) until it falls
or ``--duration`` ends; the script prints the force at which each model fell.

Run (on a shared machine, nicely)::

    nice -n 10 .venv/bin/python scripts/push_threshold.py --models 100-109 \
        --initial 5 --increment 3 --period 3 --duration 60 --workers 2
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scripts.tune_lowlevel import _seeds  # tuning models 100-149 only


def walk(job: tuple) -> dict:
    """One nominal walk of a tuning model under the staircase."""
    seed, plant, initial, increment, period, duration = job
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.model import build_model
    from sim.plant_presets import plant_options
    from sim.profile import load_profile
    from sim.push import PushSchedule
    from sim.randomize import ModelRandomization
    from sim.walk_session import SessionConfig, walk_session

    profile = load_profile("default")
    pushes = PushSchedule.paper(initial=initial, increment=increment, period=period)
    exo = SimulatedExoskeleton(
        build_model(profile, ModelRandomization(seed)), controller_model=build_model(profile),
        config=ExoConfig(step_length=0.13), plant_options=plant_options(plant), pushes=pushes)
    t0 = time.process_time()
    m = walk_session(exo, SessionConfig(duration=duration))
    force = pushes.staircase.magnitude(m.duration - 1e-9)
    return {"seed": seed, "plant": plant, "fell": m.fell, "time_walked": m.time_walked,
            "force_at_end_N": force, "cpu_s": round(time.process_time() - t0, 2)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", type=_seeds, default=list(range(100, 110)))
    p.add_argument("--plant", default="realistic")
    p.add_argument("--initial", type=float, default=5.0)
    p.add_argument("--increment", type=float, default=3.0)
    p.add_argument("--period", type=float, default=3.0)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=None, help="append one JSON line per walk")
    args = p.parse_args(argv)
    jobs = [(s, args.plant, args.initial, args.increment, args.period, args.duration)
            for s in args.models]
    t0 = time.perf_counter()
    rows = []
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for r in pool.imap_unordered(walk, jobs):
            rows.append(r)
            print(json.dumps(r), flush=True)
            if args.out is not None:
                with args.out.open("a") as f:
                    f.write(json.dumps(r) + "\n")
    fell = [r["force_at_end_N"] for r in rows if r["fell"]]
    print(json.dumps({"walks": len(rows), "falls": len(fell),
                      "fall_force_N": sorted(fell),
                      "fall_force_median_N": statistics.median(fell) if fell else None,
                      "wall_s": round(time.perf_counter() - t0, 1),
                      "load_avg": os.getloadavg()[0]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
