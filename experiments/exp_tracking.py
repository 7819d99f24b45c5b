"""``ddpc eval tracking`` (paper Fig. 6b, 6c): achieved vs desired step length, time to fall.

For every randomized model (the controller keeps the nominal model) and every desired speed
0.14-0.19 m/s at 1 s steps: nominal gait, LIP-MPC and DDPC (with a G collected on that model
at 0.10/0.12/0.15 m steps, as in the paper). Achieved step length: mean over the full steps
of each run, then mean and standard deviation over the models that walked the whole run (a
falling run's last steps are not steps of the gait); time before falling: mean and std over
all models (11 s when a run did not fall).
"""

from __future__ import annotations

import math

import numpy as np

from experiments.common import EvalOptions, execute
from experiments.gprep import GJob
from experiments.plots import errorbar_lines, grouped_bars
from experiments.report import errors, group, mean_std, ok_runs, write_table
from experiments.runs import RunSpec

SPEEDS = (0.14, 0.15, 0.16, 0.17, 0.18, 0.19)
"""Desired speeds [m/s] (1 s steps: step length = speed x 1 s)."""
CONTROLLERS = ("nominal", "lip", "ddpc")


def plan(opts: EvalOptions) -> tuple[list[GJob], list[RunSpec]]:
    """The G jobs (one per model) and the runs."""
    speeds = SPEEDS[::2] if opts.quick else SPEEDS
    jobs = {s: GJob(f"seed{s}", opts.data_root, model_seed=s) for s in opts.seeds}
    specs = []
    for seed in opts.seeds:
        for v in speeds:
            for c in CONTROLLERS:
                specs.append(RunSpec(
                    f"{c}_seed{seed}_v{v:.3f}", controller=c, model_seed=seed,
                    step_length=round(v * 1.0, 6), duration=opts.duration,
                    g_file=jobs[seed].g_file if c == "ddpc" else None,
                    tags={"speed": v, "seed": seed}))
    return list(jobs.values()), specs


def _step_errors(runs: list[dict]) -> dict[tuple[str, float, int], float]:
    """|achieved - desired step| [m] of each run that walked, by (controller, step, seed)."""
    return {(r["controller"], r["step_length"], r["tags"]["seed"]):
            abs(r["step_length_mean"] - r["step_length"])
            for r in runs if not r["fell"] and r.get("step_length_mean") is not None}


def _closer(mine: dict[int, float], err: dict, v: float) -> str:
    """'k/n': of the n models where this controller and the nominal gait both walked at step
    ``v``, on how many this controller's error (``err``: step length from the desired one, or
    |cop_x_mean| from the sole centre) was at most the nominal gait's."""
    pairs = [(e, err[("nominal", v, seed)]) for seed, e in mine.items()
             if ("nominal", v, seed) in err]
    return f"{sum(e <= n for e, n in pairs)}/{len(pairs)}"


def summarize(opts: EvalOptions, raw: dict) -> dict:
    """Tables and figures from the raw results."""
    runs = ok_runs(raw["runs"])
    err = _step_errors(runs)
    cop_x = {(r["controller"], r["step_length"], r["tags"]["seed"]): abs(r["cop_x_mean"])
             for r in runs if not r["fell"] and r.get("cop_x_mean") is not None}
    rows = []
    for (c, v), rs in group(runs, "controller", "step_length").items():
        walked = [r for r in rs if not r["fell"]]
        sl, sl_sd, n_sl = mean_std(walked, "step_length_mean")
        tw, tw_sd, _ = mean_std(rs, "time_walked")
        falls = sum(bool(r["fell"]) for r in rs)
        mine = {k[2]: e for k, e in err.items() if k[:2] == (c, v)}
        rows.append({"controller": c, "speed": v, "desired_step": v, "models": len(rs),
                     "falls": falls, "achieved_step_mean": sl, "achieved_step_std": sl_sd,
                     "models_walked": n_sl,
                     "abs_error_mm": 1e3 * float(np.mean(list(mine.values()))) if mine
                     else math.nan,
                     "closer_than_nominal": _closer(mine, err, v) if c != "nominal" else "-",
                     "time_walked_mean": tw, "time_walked_std": tw_sd,
                     "tracking_error_mean": mean_std(walked, "tracking_error")[0],
                     "cop_offset_mm": 1e3 * mean_std(walked, "cop_offset_mean")[0],
                     "cop_x_mm": 1e3 * mean_std(walked, "cop_x_mean")[0],
                     "cop_y_mm": 1e3 * mean_std(walked, "cop_y_mean")[0],
                     "cop_x_closer_than_nominal": _closer(
                         {k[2]: e for k, e in cop_x.items() if k[:2] == (c, v)}, cop_x, v)
                     if c != "nominal" else "-",
                     "qp_failures": sum(r.get("qp_failures") or 0 for r in rs),
                     "qp_solve_ms_median": mean_std(rs, "qp_solve_ms_median")[0],
                     "plan_clipped_mean": mean_std(rs, "plan_clipped_fraction")[0]})
    rows.sort(key=lambda r: (r["controller"], r["speed"]))
    cols = list(rows[0]) if rows else ["controller"]
    write_table(opts.out, "tracking", rows, cols,
                f"Tracking over {opts.models} models, {opts.duration:g} s runs")
    by_c = group(rows, "controller")
    errorbar_lines(opts.out / "fig6b_step_length.png",
                   {c: ([r["speed"] for r in rs], [r["achieved_step_mean"] for r in rs],
                        [r["achieved_step_std"] for r in rs]) for (c,), rs in by_c.items()},
                   "desired speed [m/s] (1 s steps)", "achieved step length [m]",
                   f"Achieved step length, {opts.models} models (Fig. 6b)", diagonal=True)
    speeds = sorted({r["speed"] for r in rows})
    grouped_bars(opts.out / "fig6c_time_to_fall.png", [f"{v:.2f}" for v in speeds],
                 {c: ([r["time_walked_mean"] for r in rs], [r["time_walked_std"] for r in rs])
                  for (c,), rs in by_c.items()},
                 "desired speed [m/s]", "time before falling [s]",
                 f"Time before falling (max {opts.duration:g} s) (Fig. 6c)",
                 ylim=(0, opts.duration * 1.1))
    return {"rows": rows, "errors": errors(raw["runs"]), "wall_s": raw["wall_s"]}


def run(opts: EvalOptions) -> dict:
    """Plans, executes and summarizes."""
    jobs, specs = plan(opts)
    return summarize(opts, execute(opts, jobs, specs))
