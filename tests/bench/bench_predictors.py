"""Benchmarks of the predictor family (core.predictors): fit time and closed-loop accuracy.

1. Fit time of every predictor at the paper's sizes (T=400, T_ini=10, N=20, m=4, p=6) on the
   noisy LIP walking record of ``bench_core`` (the inputs serve as iv's instruments there:
   timing only), side by side with the naive numpy pinv.
2. Accuracy on the noisy *closed-loop* LTI benchmark (core.synthetic.closed_loop_benchmark:
   two LIP axes under DCM feedback with process and measurement noise and a white
   excitation): relative error of the predicted CoM on noise-free windows with freely chosen
   inputs (what a planner does with G), median over 5 seeds, and its ratio to pinv's.
"""

from __future__ import annotations

import numpy as np

from core.hyper import PAPER_DEFAULTS
from core.predictors import PREDICTORS, PredictorSpec, fit_predictor, hankel_data, noncausality
from core.synthetic import closed_loop_benchmark, lip_walk_data, open_loop_windows
from tests.bench.bench_core import _cpu_note, _timed
from tests.bench.common import Timing, print_table, summarize, time_calls

SEEDS = (0, 1, 2, 3, 4)


def bench_fit_times(quick: bool) -> tuple[list[Timing], dict]:
    hp = PAPER_DEFAULTS
    mu, eta = lip_walk_data(hp.T, hp.dt, seed=1)
    data = hankel_data(mu, eta, hp.t_ini, hp.N, mu)
    size = f"T={hp.T} Tini={hp.t_ini} N={hp.N}: Phi {data.phi.shape[0]}x{data.phi.shape[1]}"
    reps = 10 if quick else 40
    rows, notes = [], {}
    for name in PREDICTORS:
        spec = PredictorSpec(name, ridge=hp.ridge)
        t, cpu = _timed(lambda spec=spec: fit_predictor(data, spec), reps)
        rows.append(summarize("G fit (paper sizes)", name, size, t))
        G = fit_predictor(data, spec).G
        notes[name] = (f"non-causality ratio {noncausality(G, 4, 6, hp.t_ini, hp.N):.3f}; "
                       + _cpu_note(cpu))
    naive = time_calls(lambda: data.yf @ np.linalg.pinv(data.phi), max(reps // 2, 3))
    rows.append(summarize("G fit (paper sizes)", "naive numpy pinv", size, naive))
    return rows, notes


def closed_loop_errors(T: int, t_ini: int = 10, N: int = 20) -> dict[str, list[float]]:
    """Relative prediction error of each predictor on each seed's closed-loop record."""
    out: dict[str, list[float]] = {name: [] for name in PREDICTORS}
    for seed in SEEDS:
        rec = closed_loop_benchmark(T=T, seed=seed)
        data = hankel_data(rec.u, rec.y, t_ini, N, rec.r)
        phi, yf = open_loop_windows(rec.sys, t_ini, N, input_std=rec.u.std(),
                                    state_std=rec.y.std())
        scale = np.sqrt(np.mean(yf**2))
        for name in PREDICTORS:
            G = fit_predictor(data, PredictorSpec(name, ridge=1e-10)).G
            out[name].append(float(np.sqrt(np.mean((G @ phi - yf) ** 2)) / scale))
    return out


def print_accuracy(lengths: tuple[int, ...]) -> dict:
    """The accuracy table (relative errors, median over seeds, and x pinv)."""
    res = {T: closed_loop_errors(T) for T in lengths}
    print("\n## Closed-loop LTI benchmark: relative CoM prediction error on freely planned inputs")
    print(f"(median over seeds {SEEDS}; 'x pinv' = ratio to the paper's pinv; lower is better)")
    head = f"{'predictor':<10}" + "".join(f" {'T=' + str(T):>9} {'x pinv':>7}" for T in lengths)
    print(head)
    print("-" * len(head))
    for name in PREDICTORS:
        line = f"{name:<10}"
        for T in lengths:
            med = float(np.median(res[T][name]))
            line += f" {med:>9.3f} {med / float(np.median(res[T]['pinv'])):>7.2f}"
        print(line)
    return {str(T): {k: [float(x) for x in v] for k, v in r.items()} for T, r in res.items()}


def main(quick: bool = False, quiet: bool = False) -> dict:
    """Runs both parts; prints tables unless quiet; returns the figures."""
    rows, notes = bench_fit_times(quick)
    if not quiet:
        print_table("G fit per predictor", rows, notes)
    lengths = (1000, 2000) if quick else (1000, 2000, 4000)
    acc = {str(T): closed_loop_errors(T) for T in lengths} if quiet else print_accuracy(lengths)
    return {"fit": [r.as_dict() for r in rows], "closed_loop_errors": acc}


if __name__ == "__main__":
    main()
