"""``ddpc eval payload`` (paper V-B): extra weight, DDPC with G and G^w vs the nominal gait.

Cases: the 1.63 m / 52 kg user with a 14 kg vest (the paper's), and the default user with a
20 kg load behind the pelvis. The low-level controller's model includes the payload (on our
simulator a payload it does not know stops the walk at its start: see ``eval limits``), so
the mismatch is in the planner's data only: G is collected without the payload, G^w with
it. Metric: the cumulative tracking error of the non-CoM, non-yaw outputs
over the run (10 s), e = int ||y_act - y_des||^2 dt.
"""

from __future__ import annotations

from experiments.common import EvalOptions, execute
from experiments.gprep import GJob
from experiments.plots import grouped_bars
from experiments.report import errors, group, mean_std, ok_runs, write_table
from experiments.runs import RunSpec

CASES = {
    "user52_vest14": ("user163_52kg", "vest14:14:torso:0,0,0.30"),
    "default_load20": ("default", "load20:20:pelvis:-0.10,0,0.10"),
}
"""Case name -> (profile, extra payload)."""


def plan(opts: EvalOptions) -> tuple[list[GJob], list[RunSpec]]:
    """G and G^w per case and model; nominal, DDPC G, DDPC G^w runs."""
    cases = dict(list(CASES.items())[:1]) if opts.quick else CASES
    seeds = [None] + (opts.seeds[1:] if opts.models > 1 else [])
    jobs, specs = [], []
    for name, (profile, load) in cases.items():
        for seed in seeds:
            tag = f"{name}_{'nominal' if seed is None else f'seed{seed}'}"
            g = GJob(f"{tag}_G", opts.data_root, profile=profile, model_seed=seed,
                     episode_duration=10.0)
            gw = GJob(f"{tag}_Gw", opts.data_root, profile=profile, payloads=(load,),
                      model_seed=seed, episode_duration=10.0, controller_knows_payload=True)
            jobs += [g, gw]
            base = RunSpec("", profile=profile, payloads=(load,), model_seed=seed,
                           step_length=0.12, duration=opts.duration,
                           controller_knows_payload=True,
                           tags={"case": name, "seed": seed})
            specs += [base.with_(run_id=f"nominal_{tag}", tags={**base.tags, "variant": "nominal"}),
                      base.with_(run_id=f"ddpcG_{tag}", controller="ddpc", g_file=g.g_file,
                                 tags={**base.tags, "variant": "ddpc G"}),
                      base.with_(run_id=f"ddpcGw_{tag}", controller="ddpc", g_file=gw.g_file,
                                 tags={**base.tags, "variant": "ddpc G^w"})]
    return jobs, specs


def summarize(opts: EvalOptions, raw: dict) -> dict:
    """Cumulative tracking error per case and variant."""
    runs = ok_runs(raw["runs"])
    for r in runs:
        r["case"], r["variant"] = r["tags"]["case"], r["tags"]["variant"]
    rows = []
    for (case, var), rs in group(runs, "case", "variant").items():
        e, e_sd, _ = mean_std(rs, "tracking_error")
        rows.append({"case": case, "variant": var, "models": len(rs),
                     "falls": sum(bool(r["fell"]) for r in rs), "tracking_error_mean": e,
                     "tracking_error_std": e_sd, "time_walked_mean": mean_std(
                         rs, "time_walked")[0], "cop_offset_mean": mean_std(
                         rs, "cop_offset_mean")[0], "cop_x_mean": mean_std(rs, "cop_x_mean")[0],
                     "cop_y_mean": mean_std(rs, "cop_y_mean")[0],
                     "qp_failures": sum(r.get("qp_failures") or 0 for r in rs)})
    cols = list(rows[0]) if rows else ["case"]
    write_table(opts.out, "payload", rows, cols,
                f"Payload: cumulative tracking error over {opts.duration:g} s", digits=6)
    cases = sorted({r["case"] for r in rows})
    by_v = group(rows, "variant")
    if rows:
        grouped_bars(opts.out / "payload_tracking_error.png", cases,
                     {v: ([next((r["tracking_error_mean"] for r in rs if r["case"] == c), 0.0)
                           for c in cases],
                          [next((r["tracking_error_std"] for r in rs if r["case"] == c), 0.0)
                           for c in cases]) for (v,), rs in by_v.items()},
                     "case", "cumulative tracking error e", "Payload: G vs G^w vs nominal")
    return {"rows": rows, "errors": errors(raw["runs"]), "wall_s": raw["wall_s"]}


def run(opts: EvalOptions) -> dict:
    """Plans, executes and summarizes."""
    jobs, specs = plan(opts)
    return summarize(opts, execute(opts, jobs, specs))
