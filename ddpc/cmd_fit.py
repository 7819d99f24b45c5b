"""``ddpc fit``: build G from collection episodes, report excitation and held-out error."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ddpc import argtypes as at

HELP = "build the data-driven model G from collection episodes and save it with its provenance"

PREDICTORS = ("pinv", "causal", "gamma", "iv", "spc", "arx")
"""The choices of ``--predictor`` (:data:`core.predictors.PREDICTORS`, kept here so that
``--help`` stays cheap; a test checks they agree)."""


def add_fit_arguments(p: argparse.ArgumentParser) -> None:
    """The hyperparameter options shared with ``walk`` and ``eval``."""
    p.add_argument("--T", type=at.count(1), default=400, help="data samples in the Hankel matrices")
    p.add_argument("--t-ini", type=at.count(1), default=10, help="past window T_ini [samples]")
    p.add_argument("--horizon", type=at.count(1), default=20, help="prediction horizon N [samples]")
    p.add_argument("--dt", type=at.positive(), default=0.02, help="sample spacing [s]")
    p.add_argument("--ridge", type=at.nonnegative, default=1e-4,
                   help="relative ridge of the fit [-]")
    p.add_argument("--predictor", choices=PREDICTORS, default="pinv",
                   help="how G is estimated: pinv (the paper), causal (block lower-"
                        "triangular), gamma (gamma-DDPC, LQ), iv (instrumental variables, "
                        "needs excitation records), spc (subspace, --order), arx (chained "
                        "one-step predictors, closed-loop consistent)")
    p.add_argument("--order", type=at.count(1), default=None,
                   help="spc: rank kept in the past part (default: its numerical rank)")
    p.add_argument("--causal", action="store_true", help="same as --predictor causal")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("datasets", nargs="+", help="episode files, folders or collection names")
    add_fit_arguments(p)
    p.add_argument("--skip-steps", type=at.count(0), default=1,
                   help="drop each walk's start until this many stance switches")
    p.add_argument("--out", type=Path, required=True, help="G snapshot file (.npz)")
    p.add_argument("--data", type=Path, default=None, help="data folder")


def spec_of(args: argparse.Namespace):
    """The FitSpec named by the options of :func:`add_fit_arguments`."""
    from store.fitting import FitSpec

    predictor = "causal" if getattr(args, "causal", False) else getattr(args, "predictor",
                                                                         "pinv")
    return FitSpec(T=args.T, t_ini=args.t_ini, N=args.horizon, dt=args.dt, ridge=args.ridge,
                   predictor=predictor, order=getattr(args, "order", None))


def describe(summary: dict) -> str:
    """Human-readable lines of a fit summary."""
    h = summary["holdout"]
    lines = [
        f"method {summary['method']}, Hankel columns {summary['columns']} "
        f"(samples per episode {summary['samples_per_episode']})",
        f"excitation: input rank {summary['input_rank']} / {summary['input_rows']} (m*L) "
        f"{'OK' if summary['input_rank'] == summary['input_rows'] else 'SHORT'}",
        f"regressor Phi: rank {summary['phi_rank']} / {summary['phi_rows']} rows, "
        f"cond {summary['cond']:.3g}",
        f"predictor {summary.get('predictor', 'pinv')}: non-causality ratio "
        f"{summary.get('noncausality', float('nan')):.3f} (share of G's CoP weights on CoP "
        "after the CoM predicted; 0 = causal)",
    ]
    a = summary.get("cop_authority")
    if a:
        lines.append(f"CoP authority: 1 cm of CoP held over the horizon moves the CoM by "
                     f"x {1e3 * a['g_x']:+.2f} mm, y {1e3 * a['g_y']:+.2f} mm in G; "
                     f"{1e3 * a['lip']:+.2f} mm in a LIP of {a['z']:g} m")
    if h is None:
        lines.append("held-out: none left (walk longer or lower T to score G)")
    else:
        lines.append(f"held-out N-step prediction error over {h['windows']} windows: "
                     f"RMS {1e3 * h['rms']:.2f} mm (xy {1e3 * h['rms_xy']:.2f} mm, last point "
                     f"{1e3 * h['final_rms']:.2f} mm, max {1e3 * h['max_abs']:.2f} mm)")
    return "\n".join(lines)


def check_out(out: Path, inputs: list[Path]) -> Path:
    """The snapshot file ``--out`` names (``.npz`` appended like the writer does), refused
    when it is one of the input episodes (it would be overwritten) or not a file.

    Raises:
        DataError: Naming the clash.
    """
    from core.errors import DataError

    path = out if out.suffix == ".npz" else out.with_name(out.name + ".npz")
    resolved = path.resolve()
    for p in inputs:
        if p.resolve() == resolved:
            raise DataError(f"--out {out} is one of the input episodes; write G elsewhere "
                            "(e.g. --out <data>/models/NAME.npz)", path=str(out))
    if path.exists() and not path.is_file():
        raise DataError(f"--out {out} exists and is not a file", path=str(out))
    return path


def run(args: argparse.Namespace) -> int:
    from core.errors import DataError
    from store.folder import DataStore
    from store.pipeline import fit_loaded

    store = DataStore(args.data)
    check_out(args.out, store.episode_paths(args.datasets))
    loaded = store.load_episodes(args.datasets)
    report = fit_loaded(loaded, spec_of(args), args.skip_steps)
    try:
        path = store.save_snapshot(args.out, report, loaded)
    except OSError as exc:
        raise DataError(f"cannot write the G snapshot to {args.out} ({exc.strerror or exc}); "
                        "choose a writable --out", path=str(args.out)) from exc
    print(describe(report.summary()))
    print(json.dumps({"file": str(path), "G_shape": list(report.model.G.shape),
                      **report.summary()}), flush=True)
    return 0
