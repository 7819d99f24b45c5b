"""Experiment cost benchmark: where the time of one ``ddpc eval tracking`` model goes.

Run: ``ddpc bench eval`` (or ``--quick``: 4 s walks instead of 11 s). One thread of one core.

Tables:
    1. The G job of one randomized model (seed 0): collection walks (3 x 10 s) + fit + files.
    2. One run per controller on that model at 0.15 m / 1 s steps: CPU time of each stage
       (plant + controller build, planner build, the closed-loop walk), and the planner's
       cycle and QP solve times.
The notes project the CPU time of one ``tracking`` model (G job + 6 speeds x 3 controllers)
and the wall time of ``--models 50`` on 2 workers, assuming the 2 cores are not shared.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass

from experiments.controllers import make_controller
from experiments.exp_tracking import CONTROLLERS, SPEEDS
from experiments.gprep import GJob, prepare_g
from experiments.runs import RunSpec, build_exo
from sim.walk_session import SessionConfig, walk_session
from tests.bench.common import Timing, print_table


@dataclass(frozen=True)
class RunCost:
    """CPU time of the stages of one run."""

    controller: str
    """"nominal", "lip" or "ddpc" [-]."""
    build_s: float
    """Plant + nominal model + exoskeleton (MJCF, MuJoCo, Pinocchio, controller) [s]."""
    planner_s: float
    """Planner build: nominal gait, G load, QP setup [s]."""
    walk_s: float
    """The closed-loop walk, planner cycles included [s]."""
    walked_s: float
    """Device time walked [s]."""
    stats: dict
    """The planner's statistics (cycle and solve times) [-]."""


def _cpu() -> float:
    return time.process_time()


def run_cost(spec: RunSpec) -> RunCost:
    """Times the stages of one run as :func:`experiments.runs.run_walk` does them."""
    t0 = _cpu()
    exo = build_exo(spec)
    t1 = _cpu()
    ctl = make_controller(spec, exo)
    t2 = _cpu()
    observe = getattr(ctl.planner, "observe", None)
    metrics = walk_session(exo, SessionConfig(duration=spec.duration), ctl.planner, observe)
    t3 = _cpu()
    return RunCost(spec.controller, t1 - t0, t2 - t1, t3 - t2, metrics.time_walked,
                   ctl.stats())


def _row(case: str, impl: str, seconds: float, size: str) -> Timing:
    return Timing(case, impl, size, 1e3 * seconds, 1e3 * seconds, 1)


def main(quick: bool = False, quiet: bool = False) -> dict:
    duration = 4.0 if quick else 11.0
    with tempfile.TemporaryDirectory() as tmp:
        job = GJob("bench", tmp, model_seed=0)
        c0 = _cpu()
        prepare_g(job)
        g_s = _cpu() - c0
        costs = [run_cost(RunSpec(f"{c}_bench", controller=c, model_seed=0, step_length=0.15,
                                  duration=duration,
                                  g_file=job.g_file if c == "ddpc" else None))
                 for c in CONTROLLERS]
    rows = [_row("G job (3 x 10 s walks + fit)", "prepare_g", g_s, "seed 0, T=400")]
    planner_rows = []
    for c in costs:
        size = f"{c.walked_s:g} s walked"
        rows += [_row(f"{c.controller}: build plant + exo", "build_exo", c.build_s, size),
                 _row(f"{c.controller}: build planner", "make_controller", c.planner_s, size),
                 _row(f"{c.controller}: closed-loop walk", "walk_session", c.walk_s, size)]
        st = c.stats
        if st.get("qp_solves"):
            planner_rows += [
                Timing(f"{c.controller}: planner cycle", "hook", f"{st['qp_solves']} plans",
                       st["planner_cycle_ms_median"], st["planner_cycle_ms_p99"],
                       st["qp_solves"]),
                Timing(f"{c.controller}: QP update + solve", "OSQP", f"{st['qp_solves']} plans",
                       st["qp_solve_ms_median"], st["qp_solve_ms_p99"], st["qp_solves"])]
    per_speed = sum(c.build_s + c.planner_s + c.walk_s for c in costs) * 11.0 / duration
    per_model = g_s + len(SPEEDS) * per_speed
    out = {"g_job_cpu_s": g_s, "runs": [c.__dict__ for c in costs],
           "model_cpu_s": per_model, "models50_wall_min_2workers": 50 * per_model / 2 / 60}
    if not quiet:
        print_table("one tracking model: CPU time per stage (ms, one sample each)", rows, {
            "CPU per model (G + 6 speeds x 3 controllers, scaled to 11 s walks)":
                f"{per_model:.1f} s",
            "tracking --models 50 on 2 unshared workers":
                f"{out['models50_wall_min_2workers']:.1f} min"})
        print_table("planner cycles during the walks", planner_rows)
    return out


if __name__ == "__main__":
    main()
