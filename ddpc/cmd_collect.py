"""``ddpc collect``: walk the nominal gait at several step lengths and record mu/eta."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ddpc import argtypes as at
from sim.plant_names import add_plant_argument

HELP = "record collection walks (CoP mu in R^4, CoM eta in R^6, both foot frames) as datasets"


float_list = at.number_list(at.finite)
"""Parses "0.10,0.12,0.15" (argparse type; finite numbers)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="default", help="profile name or TOML path")
    add_plant_argument(p)
    p.add_argument("--payload", action="append", default=[], metavar="NAME:KG:BODY[:X,Y,Z]",
                   help="extra payload (repeatable), e.g. load20:20:pelvis:0.05,0,0.10")
    p.add_argument("--step-lengths", type=float_list, default=(0.10, 0.12, 0.15),
                   help="step length of each episode [m] (default 0.10,0.12,0.15)")
    p.add_argument("--step-duration", type=at.positive(), default=1.0,
                   help="step duration [s]")
    p.add_argument("--duration", type=at.positive(), default=14.0,
                   help="length of each walk [s]")
    p.add_argument("--excitation", type=Path, default=None, metavar="TOML",
                   help="excitation settings ([excitation] table, see sim/excitation.py; "
                   "default 2 mm CoM-target perturbation and 2 cm step spread)")
    p.add_argument("--com-excitation", type=at.nonnegative, default=None, metavar="M",
                   help="RMS of the band-limited CoM-target perturbation per axis [m] "
                   "(default 0.002; 0: none)")
    p.add_argument("--step-spread", type=at.nonnegative, default=None, metavar="M",
                   help="vary the step length within each walk by up to +-M [m] "
                   "(default 0.02; 0: none)")
    p.add_argument("--model-seed", type=at.count(0), default=None,
                   help="walk on the randomized model with this seed (default: nominal)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default <data>/collections/<profile>)")
    p.add_argument("--data", type=Path, default=None, help="data folder (default $EXO_DDPC_DATA"
                   " or ./data)")


def excitation_of(args: argparse.Namespace):
    """The excitation of the options: the TOML file's (default
    :data:`sim.excitation.DEFAULT_EXCITATION`), then the flags on top of it (0 switches a
    part off)."""
    from dataclasses import replace

    from sim.excitation import DEFAULT_EXCITATION, Excitation

    exc = Excitation.from_toml(args.excitation) if args.excitation else DEFAULT_EXCITATION
    if args.com_excitation is not None:
        exc = replace(exc, com_amplitude=args.com_excitation)
    if args.step_spread is not None:
        exc = replace(exc, step_spread=args.step_spread)
    return exc


def run(args: argparse.Namespace) -> int:
    from sim.collect import CollectConfig, collect_episode, parse_payload, with_payloads
    from sim.model import build_model
    from sim.plant_presets import plant_options
    from sim.profile import load_profile
    from sim.randomize import ModelRandomization
    from store.folder import DataStore

    profile = with_payloads(load_profile(args.profile),
                            tuple(parse_payload(s) for s in args.payload))
    cfg = CollectConfig(tuple(args.step_lengths), args.step_duration, args.duration,
                        excitation_of(args))
    rand = None if args.model_seed is None else ModelRandomization(args.model_seed)
    # The controller believes in the nominal model (no randomization, no extra payload), as
    # in every `ddpc walk`/`eval` run that will use a G fitted on these walks.
    nominal = build_model(load_profile(args.profile))
    store = DataStore(args.data)
    out = args.out or store.collection_dir(profile.name)
    for length in cfg.step_lengths:
        t0 = time.perf_counter()
        ep = collect_episode(profile, length, cfg, rand, plant_options(args.plant),
                             controller_model=nominal)
        (path,) = store.save_episodes(out, [ep])
        m = ep.meta.extra["metrics"]
        print(json.dumps({"file": str(path), "plant": args.plant, "step_length": length,
                          "ticks": len(ep.arrays["t"]),
                          "steps": m["steps"], "step_length_mean": m["step_length_mean"],
                          "wall_s": round(time.perf_counter() - t0, 2)}), flush=True)
    return 0
