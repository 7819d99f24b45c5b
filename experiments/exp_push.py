"""``ddpc eval push`` (paper Fig. 6d): success rate under the growing push, online DDPC.

At 0.13 m/s (0.13 m steps, 1 s), every randomized model is pushed on the torso along -x with
5 N growing 3 N every 3 s from t = 0, the paper's push, kept growing for the run's duration
(default 45 s, 47 N at the end: ``ddpc eval push``; the paper's 20 s, 23 N, never made the
nominal gait fall; tuning models 100-103 fell at 38, 41, 53 and 56 N on the realistic
plant). Nominal gait vs DDPC with the online update: the first 5 s walked on the nominal
gait while collecting, then G from the last T = 250 samples, rebuilt every 1.5 s in a
background thread. Success: upright at the end of the run.
"""

from __future__ import annotations

import math

from experiments.common import EvalOptions, execute
from experiments.plots import grouped_bars
from experiments.report import errors, group, mean_std, ok_runs, write_table
from experiments.runs import RunSpec

CONTROLLERS = ("nominal", "ddpc")


def final_push(duration: float) -> float:
    """The largest force the paper's push reaches in a run of ``duration`` [N]."""
    return 5.0 + 3.0 * math.floor((duration - 1e-9) / 3.0)


def plan(opts: EvalOptions) -> list[RunSpec]:
    """The runs (no offline G: DDPC learns online)."""
    return [RunSpec(f"{c}_seed{s}", controller=c, model_seed=s, step_length=0.13,
                    duration=opts.duration, push_paper=True, online=c == "ddpc",
                    tags={"seed": s})
            for s in opts.seeds for c in CONTROLLERS]


def summarize(opts: EvalOptions, raw: dict) -> dict:
    """Success rate, time before falling, rebuild statistics."""
    rows = []
    for (c,), rs in group(ok_runs(raw["runs"]), "controller").items():
        tw, tw_sd, _ = mean_std(rs, "time_walked")
        upright = sum(not r["fell"] for r in rs)
        rows.append({"controller": "ddpc online" if c == "ddpc" else c, "models": len(rs),
                     "upright": upright, "success_rate": upright / len(rs),
                     "time_walked_mean": tw, "time_walked_std": tw_sd,
                     "cop_x_mm": 1e3 * mean_std(rs, "cop_x_mean")[0],
                     "cop_y_mm": 1e3 * mean_std(rs, "cop_y_mean")[0],
                     "final_push_N": final_push(opts.duration),
                     "qp_failures": sum(r.get("qp_failures") or 0 for r in rs),
                     "g_rebuilds_mean": mean_std(rs, "g_rebuilds")[0],
                     "g_rebuild_ms_median": mean_std(rs, "g_rebuild_ms_median")[0],
                     "planner_cycle_ms_p99": mean_std(rs, "planner_cycle_ms_p99")[0]})
    cols = list(rows[0]) if rows else ["controller"]
    write_table(opts.out, "push", rows, cols,
                f"Growing push (5 N + 3 N / 3 s), {opts.models} models, {opts.duration:g} s")
    if rows:
        grouped_bars(opts.out / "fig6d_push_success.png", ["success rate"],
                     {r["controller"]: ([r["success_rate"]], [0.0]) for r in rows},
                     "", "fraction of models upright", "Growing push at 0.13 m/s (Fig. 6d)",
                     ylim=(0, 1.05))
    return {"rows": rows, "errors": errors(raw["runs"]), "wall_s": raw["wall_s"]}


def run(opts: EvalOptions) -> dict:
    """Plans, executes and summarizes."""
    return summarize(opts, execute(opts, [], plan(opts)))
