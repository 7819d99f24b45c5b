"""``ddpc walk``: one closed-loop walking run of the simulated exoskeleton, JSON metrics.

Controllers come from the planner registry (:mod:`core.planners`): ``--controller`` offers
every registered name; :mod:`experiments.walk_planners` builds the planner (its options, G
sources for the planners that need a G). A planner that does not plan (``nominal``: the
nominal gait tracked by the low-level controller) runs without a planner hook.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ddpc import argtypes as at
from sim.plant_names import add_plant_argument

HELP = "run one closed-loop walk of the simulated exoskeleton and print JSON metrics"

_RECORD_FIELDS = {
    "t": (), "stance": (), "phase": (), "step_index": (), "mode_walking": (),
    "eta": (6,), "mu": (4,), "com": (3,), "cop": (2,), "foot_l": (3,), "foot_r": (3,),
    "force_l": (), "force_r": (), "base": (7,), "q": (12,), "qd": (12,), "tau": (12,),
    "faults": (), "y_des": (12,), "y_act": (12,),
}


def make_planner(args: argparse.Namespace, exo: Any):
    """The planner hook of ``args.controller`` (None for one that does not plan)."""
    from core import planners

    if not planners.kind(args.controller).plans:
        return None
    from experiments import walk_planners

    return walk_planners.make_planner(args, exo)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from core import planners
    from experiments.walk_planners import add_walk_arguments

    p.add_argument("--controller", choices=planners.names(), default="nominal",
                   help="who plans the CoM (default: nominal, no planner)")
    p.add_argument("--profile", default="default", help="profile name or TOML path")
    add_plant_argument(p)
    p.add_argument("--step-length", type=at.nonnegative, default=0.12, help="step length [m]")
    p.add_argument("--step-duration", type=at.positive(), default=1.0, help="step duration [s]")
    p.add_argument("--duration", type=at.positive(), default=11.0, help="run length [s]")
    p.add_argument("--seed", "--model-seed", dest="seed", type=at.count(0), default=None,
                   help="randomize the plant's user model with this seed (controller stays "
                        "on the nominal model)")
    p.add_argument("--push", type=at.finite, nargs=3, metavar=("START", "DURATION", "FORCE_X"),
                   help="one push on the torso along x [s, s, N]")
    p.add_argument("--paper-push", action="store_true",
                   help="the paper's push: 5 N along -x growing 3 N every 3 s")
    p.add_argument("--torque-limit", type=at.positive(), default=None,
                   help="plant torque limit [N m]")
    p.add_argument("--delay", type=at.nonnegative, default=0.0, help="measurement delay [s]")
    p.add_argument("--record", type=Path, default=None, help="save every tick to this .npz")
    p.add_argument("--json", action="store_true", help="print only the JSON metrics line")
    add_walk_arguments(p)


def _build(args: argparse.Namespace):
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.model import build_model
    from sim.plant_presets import plant_options
    from sim.profile import load_profile
    from sim.push import Push, PushSchedule

    profile = load_profile(args.profile)
    nominal = build_model(profile)
    plant_model = nominal
    if args.seed is not None:
        from sim.randomize import ModelRandomization

        plant_model = build_model(profile, ModelRandomization(seed=args.seed))
    pushes = None
    if args.push or args.paper_push:
        base = PushSchedule.paper() if args.paper_push else PushSchedule()
        extra = () if not args.push else (
            Push(args.push[0], args.push[1], (args.push[2], 0.0, 0.0)),)
        pushes = PushSchedule(pushes=extra, staircase=base.staircase)
    options = plant_options(args.plant, torque_limit=args.torque_limit, delay=args.delay)
    exo = SimulatedExoskeleton(
        plant_model, controller_model=nominal,
        config=ExoConfig(step_length=args.step_length, duration=args.step_duration),
        plant_options=options, pushes=pushes,
    )
    return exo, profile


def run(args: argparse.Namespace) -> int:
    from sim.walk_session import SessionConfig, walk_session

    exo, profile = _build(args)
    planner = make_planner(args, exo)
    recorder, on_tick = None, None
    if args.record is not None:
        from sim.dataset import TickRecorder

        recorder = TickRecorder(_RECORD_FIELDS, capacity=round(args.duration / exo.dt) + 1)

        def on_tick(s) -> None:
            recorder.append(
                t=s.t, stance=s.stance, phase=s.phase, step_index=s.step_index,
                mode_walking=float(s.mode in ("walking", "stopping", "estop")),
                eta=s.eta, mu=s.mu, com=s.com, cop=s.cop, foot_l=s.foot_l, foot_r=s.foot_r,
                force_l=s.force_l, force_r=s.force_r, base=s.base, q=s.q, qd=s.qd, tau=s.tau,
                faults=s.faults, y_des=exo.ctl.targets.y, y_act=exo.ctl.y_act,
            )

    observe = getattr(planner, "observe", None)  # planner hooks that watch every tick
    if observe is not None:
        record = on_tick

        def on_tick(s) -> None:
            observe(s)
            if record is not None:
                record(s)

    metrics = walk_session(exo, SessionConfig(duration=args.duration), planner, on_tick)
    out = {"controller": args.controller, "plant": exo.plant_options.name, "profile": profile.name,
           "step_length_target": args.step_length, **metrics.as_dict()}
    if hasattr(planner, "stats"):  # planner hooks report their QP statistics
        planner.close()
        out.update(planner.stats.as_dict())
        out["plan_clipped_fraction"] = exo.ctl.deviation.clipped_fraction
    if recorder is not None:
        _save(recorder, args, exo, profile, out)
    if not args.json:
        for key, value in out.items():
            print(f"{key:>20}: {value}")
    print(json.dumps(out))
    sys.stdout.flush()
    return 0


def _save(recorder, args, exo, profile, metrics: dict) -> None:
    from dataclasses import asdict

    from sim.dataset import DatasetMeta

    gait = {k: v for k, v in asdict(exo.gait).items() if isinstance(v, int | float)}
    meta = DatasetMeta.for_profile(
        profile, None if args.seed is None else exo.model.randomization,
        gait=gait, kind="run", dt=exo.dt,
        extra={"controller": args.controller, "metrics": metrics},
    )
    path = recorder.save(args.record, meta)
    if not args.json:
        print(f"recorded {recorder.n} ticks to {path}")
