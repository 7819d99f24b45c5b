"""G's CoP authority on tuning models 100-149, per collection excitation and ridge.

For every tuning model and excitation level the collection walks of ``scripts/tune_ddpc.py``
(the runs' nominal-model low-level controller, default plant, cached) are fitted once per
ridge (:func:`experiments.authority.authority_rows`); one JSON line per fit goes to
``--out`` and a table (mean, min and max over the models) to stdout.

Run (nicely, one process)::

    nice -n 10 .venv/bin/python scripts/g_authority.py --models 100-103 \
        --levels 0:0,3:20 --ridges 1e-8,1e-6,1e-5,1e-4 --predictors pinv,arx \
        --out /tmp/g_authority.jsonl

``--levels``: ``COM:SPREAD`` pairs in mm, the CoM-target perturbation RMS and the step-length
spread of :class:`sim.excitation.Excitation`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scripts.tune_ddpc import _episodes  # the tuning sweep's cached collections
from scripts.tune_lowlevel import _seeds  # tuning models 100-149 only


def _levels(text: str) -> list[tuple[float, float]]:
    """``COM:SPREAD`` mm pairs -> (com_amplitude, step_spread) [m]."""
    out = []
    for pair in text.split(","):
        com, _, spread = pair.partition(":")
        out.append((float(com) / 1e3, float(spread or 0) / 1e3))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", type=_seeds, default=_seeds("100-103"))
    p.add_argument("--levels", type=_levels, default=_levels("0:0,3:20,6:20"))
    p.add_argument("--ridges", default="1e-8,1e-6,1e-5,1e-4")
    p.add_argument("--predictors", default="pinv", help="comma-separated core.predictors names")
    p.add_argument("--T", type=int, default=None, help="samples of the fit (default FitSpec's)")
    p.add_argument("--cache", type=Path, default=Path("/tmp/tune_ddpc"))
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    import numpy as np

    from core.errors import DdpcError
    from experiments.authority import authority_rows
    from store.fitting import FitSpec
    from store.pipeline import as_loaded, samples_of

    args.cache.mkdir(parents=True, exist_ok=True)
    ridges = tuple(float(r) for r in args.ridges.split(","))
    fit = FitSpec() if args.T is None else FitSpec(T=args.T)
    table: dict[tuple[str, float, float, float], list[dict]] = {}
    for com, spread in args.levels:
        for seed in args.models:
            for pred in args.predictors.split(","):
                base = replace(fit, predictor=pred)
                try:
                    eps = _episodes(seed, com, spread, args.cache)
                    samples = samples_of(as_loaded(eps), base.dt)
                    rows = [r.as_dict() for r in authority_rows(samples, ridges, base)]
                except DdpcError as exc:
                    rows = [{"ridge": r, "error": exc.message} for r in ridges]
                for r in rows:
                    line = {"seed": seed, "predictor": pred, "T": base.T, "com_mm": com * 1e3,
                            "spread_mm": spread * 1e3, **r}
                    with args.out.open("a") as f:
                        f.write(json.dumps(line) + "\n")
                    print(json.dumps(line), flush=True)
                    table.setdefault((pred, com, spread, r["ridge"]), []).append(line)
    n_models = len(args.models)
    print(f"\n{n_models} models; ratio = G's CoM response to a held CoP step / the LIP's "
          "(1: the LIP; < 0: the wrong sign)")
    print("\n| predictor | CoM exc [mm] | step spread [mm] | ridge | ratio_x mean (min, max) "
          "| ratio_y mean (min, max) | held-out xy [mm] | input rank | Phi rank | cond |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (pred, com, spread, ridge), rows in table.items():
        ok = [r for r in rows if "error" not in r]
        if not ok:
            print(f"| {pred} | {com * 1e3:g} | {spread * 1e3:g} | {ridge:g} | no fit | | | | | |")
            continue
        rx, ry = [r["ratio_x"] for r in ok], [r["ratio_y"] for r in ok]
        print(f"| {pred} | {com * 1e3:g} | {spread * 1e3:g} | {ridge:g} | {np.mean(rx):+.2f} "
              f"({min(rx):+.2f}, {max(rx):+.2f}) | {np.mean(ry):+.2f} ({min(ry):+.2f}, "
              f"{max(ry):+.2f}) | "
              f"{1e3 * np.mean([r['holdout_rms_xy'] for r in ok]):.2f} | "
              f"{min(r['input_rank'] for r in ok)}/{ok[0]['input_rows']} | "
              f"{min(r['phi_rank'] for r in ok)}/{ok[0]['phi_rows']} | "
              f"{np.median([r['cond'] for r in ok]):.1e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
