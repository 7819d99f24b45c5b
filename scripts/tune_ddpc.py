"""DDPC tuning walks on randomized models 100-149 only: predictor, ridge, excitation, Q/R and
the lateral re-centring, one change at a time around a base.

For every tuning model the collection walks run once per excitation (on the runs' nominal
low-level controller, as ``experiments.gprep``) and are cached; each candidate fits its G
from them and walks DDPC at each speed (1 s steps, default plant). A walk records: fell,
time walked, ``cop_x_mean``/``cop_y_mean`` and the per-step mean lateral CoM offset from the
reference (the drift). The choice rule, fixed before the sweep: fewest falls, then the
smallest mean ``|cop_x_mean|``, then the smallest mean of each walk's largest lateral offset;
the best candidate by that order is the choice. Round one changes one thing at a time from
the base; round two combines the best single change with the others.

Run (nicely, one process)::

    nice -n 10 .venv/bin/python scripts/tune_ddpc.py --models 100-102 --speeds 0.16,0.19 \
        --out docs/eval/ddpc_tuning.jsonl

One JSON line per walk is appended to ``--out``; the summary table goes to stdout.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scripts.tune_lowlevel import _seeds  # tuning models 100-149 only

BASE = {"predictor": "pinv", "ridge": 1e-8, "excitation": 0.0, "spread": 0.0, "R": 1.0,
        "recentring": 20.0}
"""The base candidate: the paper's pinv G and weights, no excitation, re-centring on."""

CANDIDATES = {
    "base": {},
    "no_recentring": {"recentring": None},
    "causal": {"predictor": "causal"},
    "ridge_1e-4": {"ridge": 1e-4},
    "exc": {"excitation": 0.003, "spread": 0.02},
    "iv_exc": {"predictor": "iv", "excitation": 0.003, "spread": 0.02},
    "R_10": {"R": 10.0},
    # second round: the first round's best single change (ridge 1e-4, the only one without a
    # fall) combined with each of the others that lowered |cop_x_mean|
    "ridge_1e-4+causal": {"ridge": 1e-4, "predictor": "causal"},
    "ridge_1e-4+exc": {"ridge": 1e-4, "excitation": 0.003, "spread": 0.02},
    # the nominal gait on the same walk (no planner): what DDPC must beat
    "nominal": {"planner": None},
    # on the plant with the mechanics (0c00472): the ridge grid x the excitation that the
    # collection walks survive (3 mm; 6 mm fell in 5 of 12 collection walks on models
    # 100-103, 10 mm in all), and the closed-loop-consistent arx predictor
    # (scripts/g_authority.py: the only one with the LIP's sign at T = 400)
    "ridge_1e-6": {"ridge": 1e-6},
    "ridge_1e-5": {"ridge": 1e-5},
    "ridge_1e-6+exc": {"ridge": 1e-6, "excitation": 0.003, "spread": 0.02},
    "ridge_1e-5+exc": {"ridge": 1e-5, "excitation": 0.003, "spread": 0.02},
    "arx": {"predictor": "arx"},
    "arx_1e-6": {"predictor": "arx", "ridge": 1e-6},
    "arx_1e-4": {"predictor": "arx", "ridge": 1e-4},
    "arx+exc": {"predictor": "arx", "excitation": 0.003, "spread": 0.02},
    # round two (declared before it ran): round one's winner (ridge 1e-4 + 3 mm) cannot be
    # the default: 3 mm made the nominal-model collection walk at 0.10 m fall on the ideal
    # plant (5.9 s); 2 mm walked all six nominal-model collections on both plants
    "ridge_1e-4+exc2": {"ridge": 1e-4, "excitation": 0.002, "spread": 0.02},
    "ridge_1e-5+exc2": {"ridge": 1e-5, "excitation": 0.002, "spread": 0.02},
    # round three (declared before it ran): the low ridges centre the CoP but fall at the
    # first planned touchdown with the CoM target 2-3 cm off the nominal; a tighter bound on
    # the plan's deviation (the controller's plan_deviation_limit, 5 cm) may keep them up
    "ridge_1e-6+lim2": {"ridge": 1e-6, "limit": 0.02},
    "ridge_1e-6+lim1": {"ridge": 1e-6, "limit": 0.01},
    "ridge_1e-8+lim1": {"ridge": 1e-8, "limit": 0.01},
    "ridge_1e-5+exc2+lim2": {"ridge": 1e-5, "excitation": 0.002, "spread": 0.02,
                             "limit": 0.02},
    # round four (declared before it ran): round three's winner bounds the low-level
    # controller, which LIP-MPC shares; DDPC's own soft CoM tube around its reference
    # (DdpcHook.com_tube) is the planner-side version of that bound
    "ridge_1e-6+tube1": {"ridge": 1e-6, "tube": 0.01},
    "ridge_1e-6+tube2": {"ridge": 1e-6, "tube": 0.02},
}
"""One change from the base each, then combinations (name -> changed fields)."""


def _episodes(seed: int, excitation: float, spread: float, cache: Path):
    """The collection walks of one tuning model that did not fall (cached per excitation)."""
    from core.errors import CollectionFell
    from experiments.runs import (
        RunSpec,
        build_exo,
        plant_options_of,
        plant_profile,
        randomization_of,
    )
    from sim.collect import CollectConfig, collect_episode
    from sim.excitation import Excitation

    spec = RunSpec("g", controller="ddpc", model_seed=seed)
    cfg = CollectConfig(episode_duration=10.0,
                        excitation=Excitation(com_amplitude=excitation, step_spread=spread))
    options = plant_options_of(spec)
    # the plant and the collection settings name the cache file: a changed default plant
    # (e.g. the mechanics of 0c00472) never reuses walks collected on the old one
    tag = hashlib.sha1(repr((options, cfg)).encode()).hexdigest()[:10]
    path = cache / f"episodes_{seed}_{excitation:g}_{spread:g}_{tag}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    exo = build_exo(spec)
    eps = []
    for length in cfg.step_lengths:  # as experiments.gprep: a walk that falls is left out
        try:
            eps.append(collect_episode(plant_profile(spec), length, cfg, randomization_of(spec),
                                       options, controller_model=exo.controller_model))
        except CollectionFell as exc:
            print(json.dumps({"seed": seed, "collection_fell": length,
                              "time": exc.diagnostics.get("time")}), flush=True)
    if not eps:
        raise CollectionFell(f"every collection walk of model {seed} fell")
    path.write_bytes(pickle.dumps(eps))
    return eps


def walk(seed: int, speed: float, cand: dict, cache: Path, duration: float) -> dict:
    """One DDPC tuning walk of the candidate; the JSON line."""
    import numpy as np

    from core.ddpc_hook import DdpcHook
    from core.planners import hyper_for
    from core.recentre import RecentringSpec
    from experiments.runs import RunSpec, build_exo
    from sim.gait_library import nominal_gait
    from sim.walk_session import SessionConfig, walk_session
    from store.fitting import FitSpec
    from store.pipeline import as_loaded, fit_loaded

    c = {**BASE, **cand}
    if "planner" in cand:  # the nominal gait: G only for the reference of the offsets
        c = {**BASE, **cand, "excitation": 0.0, "spread": 0.0}
    eps = _episodes(seed, c["excitation"], c["spread"], cache)
    model = fit_loaded(as_loaded(eps), FitSpec(ridge=c["ridge"],
                                                predictor=c["predictor"])).model
    spec = RunSpec("t", controller="ddpc", model_seed=seed, step_length=speed,
                   duration=duration)
    exo = build_exo(spec)
    if "limit" in c:  # the controller's bound on the plan's CoM deviation [m]
        exo.ctl.deviation.limit = float(c["limit"])
    gait = nominal_gait(exo.controller_model, exo.gait.step_length, exo.gait.duration).reference
    hp = hyper_for(model.t_ini, model.horizon, 0.02, max(model.samples, 1)).replace(
        ridge=c["ridge"], R=(c["R"],) * 4)
    rc = None if c["recentring"] is None else RecentringSpec(rate=c["recentring"])
    hook = DdpcHook(gait, hp, model=model, recentring=rc, com_tube=c.get("tube"))
    per: dict[int, list[float]] = {}

    planner = None if "planner" in cand else hook

    def on_tick(s) -> None:
        if planner is not None:
            hook.observe(s)
        if s.mode == "walking" and s.step_index >= 2 and s.seq % 10 == 0:
            e = hook._lateral_error(s)
            if np.isfinite(e):
                per.setdefault(s.step_index, []).append(e)

    t0 = time.perf_counter()
    m = walk_session(exo, SessionConfig(duration=duration), planner, on_tick)
    lateral = [1e3 * float(np.mean(per[k])) for k in sorted(per)]
    return {"seed": seed, "speed": speed, **c, "fell": m.fell, "time_walked": m.time_walked,
            "cop_x_mm": 1e3 * m.cop_x_mean, "cop_y_mm": 1e3 * m.cop_y_mean,
            "lateral_mm": [round(v, 1) for v in lateral],
            "lateral_max_mm": max((abs(v) for v in lateral), default=float("nan")),
            "qp_failures": hook.stats.as_dict().get("qp_failures"),
            "wall_s": round(time.perf_counter() - t0, 1)}


def score(rows: list[dict]) -> tuple[int, float, float]:
    """(falls, mean |cop_x_mean| [mm], mean largest lateral offset [mm]): lower is better."""
    import numpy as np

    falls = sum(bool(r["fell"]) for r in rows)
    walked = [r for r in rows if not r["fell"]] or rows
    return (falls, float(np.mean([abs(r["cop_x_mm"]) for r in walked])),
            float(np.mean([r["lateral_max_mm"] for r in walked])))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", type=_seeds, default=_seeds("100-102"))
    p.add_argument("--speeds", default="0.16,0.19")
    p.add_argument("--duration", type=float, default=11.0)
    p.add_argument("--candidates", default=",".join(CANDIDATES))
    p.add_argument("--cache", type=Path, default=Path("/tmp/tune_ddpc"))
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    from core.errors import DdpcError

    args.cache.mkdir(parents=True, exist_ok=True)
    speeds = [float(v) for v in args.speeds.split(",")]
    done = {}
    if args.out.exists():  # resume: walks already recorded are not walked again
        for line in args.out.read_text().splitlines():
            r = json.loads(line)
            done[(r["candidate"], r["seed"], r["speed"])] = r
    results: dict[str, list[dict]] = {}
    for name in args.candidates.split(","):
        for seed in args.models:
            for v in speeds:
                key = (name, seed, v)
                if key not in done:
                    try:
                        row = {"candidate": name, **walk(seed, v, CANDIDATES[name], args.cache,
                                                         args.duration)}
                    except DdpcError as exc:  # no G for this candidate: it cannot be chosen
                        row = {"candidate": name, "seed": seed, "speed": v, "error": exc.message,
                               "fell": True, "cop_x_mm": float("nan"),
                               "lateral_max_mm": float("nan"), "wall_s": 0.0}
                    with args.out.open("a") as f:
                        f.write(json.dumps(row) + "\n")
                    done[key] = row
                    print(json.dumps({k: row[k] for k in ("candidate", "seed", "speed", "fell",
                                      "cop_x_mm", "lateral_max_mm", "wall_s")}), flush=True)
                results.setdefault(name, []).append(done[key])
    print("\n| candidate | falls | mean abs cop_x [mm] | mean max lateral [mm] |")
    print("|---|---|---|---|")
    for name, rows in results.items():
        f, cx, lat = score(rows)
        print(f"| {name} | {f}/{len(rows)} | {cx:.1f} | {lat:.1f} |")
    best = min((n for n in results if "planner" not in CANDIDATES[n]),
               key=lambda n: score(results[n]))
    print(f"\nchosen: {best} {json.dumps({**BASE, **CANDIDATES[best]})}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
