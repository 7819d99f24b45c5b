"""``ddpc eval limits``: each controller's breaking point along each axis of mismatch.

For a controller and an axis, the run is an 11 s walk at 0.15 m steps on the default
profile with one mismatch of size x; bisection finds the largest x it still walks the whole
run under (the first probe is x = 0, the second the top of the range). DDPC uses one G
collected on the nominal plant (the mismatch is not in its data). Axes:

* ``push``: a 0.2 s push on the torso along -x at t = 4.3 s, force x [N] (impulse 0.2 x);
* ``com_back`` / ``com_fwd``: the user's HAT CoM moved back/forward by x [m];
* ``payload_mass``: x kg on the torso 0.15 m behind and 0.2 m above the hips [kg];
* ``payload_back``: 20 kg on the torso, x m behind the hips [m];
* ``speed``: step length x at 1 s steps [m/s];
* ``noise``: Gaussian CoM and CoP measurement noise of std x [m];
* ``delay``: measurement delay x [s].
"""

from __future__ import annotations

from dataclasses import dataclass

from experiments.common import EvalOptions, check_folder, claim_folder, log, stage
from experiments.executor import open_executor
from experiments.gprep import GJob, g_tasks
from experiments.parallel import Task
from experiments.plots import grouped_bars
from experiments.report import write_table
from experiments.runs import RunSpec, run_walk

AXES: dict[str, tuple[float, float, str]] = {
    "push": (0.0, 800.0, "N (0.2 s)"),
    "com_back": (0.0, 0.30, "m"),
    "com_fwd": (0.0, 0.30, "m"),
    "payload_mass": (0.0, 60.0, "kg"),
    "payload_back": (0.0, 0.50, "m"),
    "speed": (0.15, 0.25, "m/s"),
    "noise": (0.0, 0.03, "m"),
    "delay": (0.0, 0.10, "s"),
}
"""Axis -> (lowest, highest value searched, unit)."""
CONTROLLERS = ("nominal", "lip", "ddpc")


def spec_at(base: RunSpec, axis: str, x: float) -> RunSpec:
    """The run with mismatch ``x`` on ``axis``."""
    rid = f"{base.run_id}_{axis}_{x:.5g}"
    if axis == "push":
        return base.with_(run_id=rid, push_impulse=(4.3, 0.2, -x) if x > 0 else None)
    if axis in ("com_back", "com_fwd"):
        return base.with_(run_id=rid, com_offset_x=-x if axis == "com_back" else x)
    if axis == "payload_mass":
        return base.with_(run_id=rid, payloads=(f"bag:{x:.4g}:torso:-0.15,0,0.2",) if x else ())
    if axis == "payload_back":
        return base.with_(run_id=rid, payloads=(f"bag:20:torso:{-x:.4g},0,0.2",))
    if axis == "speed":
        return base.with_(run_id=rid, step_length=x)
    if axis == "noise":
        return base.with_(run_id=rid, noise=x)
    if axis == "delay":
        return base.with_(run_id=rid, delay=x)
    raise KeyError(axis)


@dataclass(frozen=True)
class Bisection:
    """One (controller, axis) search."""

    base: RunSpec
    """The unperturbed run (controller, G, duration)."""
    axis: str
    """Which mismatch."""
    iterations: int
    """Bisection steps after the two end probes."""


def _walks(spec: RunSpec) -> tuple[bool, dict]:
    r = run_walk(spec)
    return (not r["fell"]), {"x_run": spec.run_id, "fell": r["fell"],
                             "time_walked": r["time_walked"]}


def bisect(job: Bisection) -> dict:
    """Largest value that still walks the whole run (see the module docstring)."""
    lo, hi, unit = AXES[job.axis]
    probes = []
    ok, info = _walks(spec_at(job.base, job.axis, lo))
    probes.append({"x": lo, **info})
    if not ok:
        return {"axis": job.axis, "controller": job.base.controller, "limit": None,
                "unit": unit, "note": "falls without mismatch", "probes": probes}
    ok, info = _walks(spec_at(job.base, job.axis, hi))
    probes.append({"x": hi, **info})
    if ok:
        return {"axis": job.axis, "controller": job.base.controller, "limit": hi,
                "unit": unit, "note": "walks at the top of the range", "probes": probes}
    for _ in range(job.iterations):
        mid = 0.5 * (lo + hi)
        ok, info = _walks(spec_at(job.base, job.axis, mid))
        probes.append({"x": mid, **info})
        lo, hi = (mid, hi) if ok else (lo, mid)
    return {"axis": job.axis, "controller": job.base.controller, "limit": lo, "unit": unit,
            "first_fall": hi, "note": "", "probes": probes}


def run(opts: EvalOptions) -> dict:
    """G on the nominal plant, then one bisection task per (controller, axis)."""
    check_folder(opts)
    g = GJob("nominal", opts.data_root, episode_duration=10.0, plant=opts.plant)
    axes = ("push", "com_back", "speed") if opts.quick else tuple(AXES)
    iters = 3 if opts.quick else 5
    tasks = []
    for c in CONTROLLERS:
        base = RunSpec(f"{c}", controller=c, plant=opts.plant, step_length=0.15,
                       duration=opts.duration,
                       g_file=g.g_file if c == "ddpc" else None)
        tasks += [Task(f"limit_{c}_{a}", bisect, Bisection(base, a, iters)) for a in axes]
    with open_executor(opts.executor_spec, log(opts)) as ex:
        claim_folder(opts)
        graw = stage(opts, ex, g_tasks([g]), "G")
        res = stage(opts, ex, tasks, "limit")
    rows = [{k: v for k, v in r.items() if k != "probes"} for r in res.values()]
    rows.sort(key=lambda r: (r.get("axis", ""), r.get("controller", "")))
    cols = ["axis", "controller", "limit", "first_fall", "unit", "note", "error"]
    write_table(opts.out, "limits", rows, cols,
                f"Breaking points ({opts.duration:g} s walks at 0.15 m steps, {iters} bisections)")
    done = [r for r in rows if "error" not in r]
    axes_done = sorted({r["axis"] for r in done})
    if done:
        frac = {c: ([_frac(done, c, a) for a in axes_done], [0.0] * len(axes_done))
                for c in CONTROLLERS}
        grouped_bars(opts.out / "limits.png", axes_done, frac, "axis",
                     "limit / top of range", "Breaking point per axis (1 = never fell)",
                     ylim=(0, 1.05))
    errs = [f"{k}: {r['error']}" for k, r in res.items() if "error" in r]
    errs += [f"{k}: {(graw[f'g_{g.key}'] or {}).get('error')}"
             for k in graw if "error" in graw[k]]
    return {"rows": rows, "errors": errs, "wall_s": None}


def _frac(rows: list[dict], controller: str, axis: str) -> float:
    lo, hi, _ = AXES[axis]
    for r in rows:
        if r["controller"] == controller and r["axis"] == axis:
            return 0.0 if r["limit"] is None else (r["limit"] - lo) / (hi - lo)
    return 0.0
