"""``ddpc eval speeds`` (paper Fig. 6a): DDPC at increasing desired speeds, several step times.

Step length = speed x step duration, capped at 0.2 m (faster speeds at that duration are not
run). G is collected per model and step duration at 0.10/0.12/0.15 m steps. Reported: the
fraction of models that walk the whole run and the achieved speed (achieved step length over
the step duration), mean and std over the models that walked the whole run.
"""

from __future__ import annotations

from experiments.common import EvalOptions, execute
from experiments.gprep import GJob
from experiments.plots import errorbar_lines, grouped_bars
from experiments.report import errors, group, mean_std, ok_runs, write_table
from experiments.runs import RunSpec

SPEEDS = (0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22, 0.24)
"""Desired speeds [m/s]."""
DURATIONS = (0.8, 1.0, 1.2)
"""Step durations [s]."""
MAX_STEP = 0.2
"""Largest step length run [m]."""


def plan(opts: EvalOptions) -> tuple[list[GJob], list[RunSpec]]:
    """G per (model, step duration) and the DDPC runs."""
    durations = (1.0,) if opts.quick else DURATIONS
    speeds = SPEEDS[1::3] if opts.quick else SPEEDS
    jobs, specs = {}, []
    for seed in opts.seeds:
        for d in durations:
            job = GJob(f"seed{seed}_d{d:.2f}", opts.data_root, model_seed=seed, step_duration=d,
                       episode_duration=max(10.0, 10 * d))
            jobs[job.key] = job
            for v in speeds:
                length = round(v * d, 6)
                if length > MAX_STEP + 1e-9:
                    continue
                specs.append(RunSpec(f"ddpc_seed{seed}_d{d:.2f}_v{v:.3f}", controller="ddpc",
                                     model_seed=seed, step_length=length, step_duration=d,
                                     duration=opts.duration, g_file=job.g_file,
                                     tags={"speed": v, "seed": seed}))
    return list(jobs.values()), specs


def summarize(opts: EvalOptions, raw: dict) -> dict:
    """Table and figure."""
    rows = []
    for (d, v), rs in group(ok_runs(raw["runs"]), "step_duration", "speed").items():
        sl, sd, n = mean_std([r for r in rs if not r["fell"]], "step_length_mean")
        rows.append({"step_duration": d, "speed": v, "step_length": round(v * d, 4),
                     "models": len(rs), "walked_full": sum(not r["fell"] for r in rs),
                     "achieved_speed_mean": sl / d if n else None,
                     "achieved_speed_std": sd / d if n else None,
                     "time_walked_mean": mean_std(rs, "time_walked")[0],
                     "cop_x_mm": 1e3 * mean_std(rs, "cop_x_mean")[0],
                     "cop_y_mm": 1e3 * mean_std(rs, "cop_y_mean")[0],
                     "qp_failures": sum(r.get("qp_failures") or 0 for r in rs)})
    rows.sort(key=lambda r: (r["step_duration"], r["speed"]))
    cols = list(rows[0]) if rows else ["step_duration"]
    write_table(opts.out, "speeds", rows, cols, f"DDPC speeds over {opts.models} models")
    series = {}
    for (d,), rs in group(rows, "step_duration").items():
        rs = [r for r in rs if r["achieved_speed_mean"] is not None]
        if rs:
            series[f"ddpc, {d:g} s steps"] = ([r["speed"] for r in rs],
                                              [r["achieved_speed_mean"] for r in rs],
                                              [r["achieved_speed_std"] for r in rs])
    fig = opts.out / "fig6a_speeds.png"
    if series:
        errorbar_lines(fig, series, "desired speed [m/s]", "achieved speed [m/s]",
                       "DDPC at increasing speeds (Fig. 6a)", diagonal=True)
    elif rows:  # no run walked the whole time: show that, not a stale figure
        speeds = sorted({r["speed"] for r in rows})
        grouped_bars(fig, [f"{v:.2f}" for v in speeds],
                     {f"ddpc, {d:g} s steps": (
                         [next((r["time_walked_mean"] for r in rs if r["speed"] == v), 0.0)
                          for v in speeds], [0.0] * len(speeds))
                      for (d,), rs in group(rows, "step_duration").items()},
                     "desired speed [m/s]", "time walked [s]",
                     f"DDPC at increasing speeds: no run walked {opts.duration:g} s (Fig. 6a)",
                     ylim=(0, opts.duration * 1.1))
    return {"rows": rows, "errors": errors(raw["runs"]), "wall_s": raw["wall_s"]}


def _with_speed(raw: dict) -> dict:
    for r in raw["runs"]:
        if "tags" in r:
            r["speed"] = r["tags"]["speed"]
    return raw


def run(opts: EvalOptions) -> dict:
    """Plans, executes and summarizes."""
    jobs, specs = plan(opts)
    return summarize(opts, _with_speed(execute(opts, jobs, specs)))
