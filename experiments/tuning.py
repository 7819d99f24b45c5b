"""Grid search over (dt, T, T_ini, N) scored by held-out prediction error (paper, IV-A).

For one dt every combination (and every predictor of ``--predictor``) is scored on the same
held-out samples: the held-out part of
each episode starts after the largest training share of the grid at that dt. Scores at
different dt cover different horizons N*dt (printed alongside): compare them knowingly.
Held-out data come from the same closed loop as the fit, where least squares (pinv) is the
best linear predictor by construction: a bias-correcting predictor (iv, arx) can score worse
here and still predict better what a *planned* CoP does (``ddpc bench predictors``); judge
predictors also by closed-loop walks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from core.errors import DdpcError
from sim.dataset import Dataset
from store.fitting import FitSpec, fit_episodes
from store.pipeline import samples_of


@dataclass(frozen=True)
class TuneGrid:
    """The values searched."""

    dt: tuple[float, ...]
    """Sample spacings [s]."""
    T: tuple[int, ...]
    """Data lengths [samples]."""
    t_ini: tuple[int, ...]
    """Past windows [samples]."""
    N: tuple[int, ...]
    """Horizons [samples]."""
    ridge: float = 1e-4
    """Relative ridge of every fit [-] (the fit's default, ``store.fitting.FitSpec``)."""
    predictors: tuple[str, ...] = ("pinv",)
    """Predictors compared (:data:`core.predictors.PREDICTORS`) [-]."""


@dataclass(frozen=True)
class TuneRow:
    """One combination and its score (or why it could not be fitted)."""

    dt: float
    """[s]"""
    T: int
    """[samples]"""
    t_ini: int
    """[samples]"""
    N: int
    """[samples]"""
    score: float
    """The ranking error (inf when not fitted) [m]."""
    rms: float
    """Held-out RMS over all outputs [m]."""
    rms_xy: float
    """Held-out RMS over the xy outputs [m]."""
    final_rms: float
    """Held-out RMS at the last horizon point [m]."""
    cond: float
    """Conditioning of Phi [-]."""
    windows: int
    """Held-out windows scored [-]."""
    error: str = ""
    """Why the fit failed ("" when it did not)."""
    predictor: str = "pinv"
    """Predictor of the fit [-]."""
    noncausality: float = math.nan
    """Non-causality ratio of G [-]."""

    def as_dict(self) -> dict:
        """JSON-ready dict (inf as None)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def grid_search(loaded: list[tuple[Path | str, Dataset]], grid: TuneGrid,
                score: str = "rms_xy") -> list[TuneRow]:
    """Fits every combination; returns the rows ranked by ``score`` (failures last)."""
    rows: list[TuneRow] = []
    n_ep = len(loaded)
    for dt in grid.dt:
        records = samples_of(loaded, dt)
        share = math.ceil(max(grid.T) / n_ep)
        holdout_after = share * dt
        for pred, T, t_ini, N in itertools.product(grid.predictors, grid.T, grid.t_ini,
                                                   grid.N):
            spec = FitSpec(T=T, t_ini=t_ini, N=N, dt=dt, ridge=grid.ridge, predictor=pred)
            try:
                rep = fit_episodes(records, spec, holdout_after)
            except DdpcError as exc:
                rows.append(TuneRow(dt, T, t_ini, N, math.inf, math.nan, math.nan, math.nan,
                                    math.nan, 0, exc.message, pred))
                continue
            h = rep.holdout
            if h is None:
                rows.append(TuneRow(dt, T, t_ini, N, math.inf, math.nan, math.nan, math.nan,
                                    rep.cond, 0, "no held-out window left", pred,
                                    rep.noncausality))
                continue
            rows.append(TuneRow(dt, T, t_ini, N, getattr(h, score), h.rms, h.rms_xy,
                                h.final_rms, rep.cond, h.windows, "", pred, rep.noncausality))
    return sorted(rows, key=lambda r: (r.score, r.dt, r.T))


def format_table(rows: list[TuneRow], score: str) -> str:
    """A ranked fixed-width table [mm]."""
    head = (f"{'rank':>4} {'pred':>6} {'dt[s]':>6} {'T':>5} {'T_ini':>5} {'N':>4} "
            f"{'N*dt[s]':>7} {score + '[mm]':>12} {'rms[mm]':>8} {'last[mm]':>8} {'cond':>9} "
            f"{'noncaus':>7} {'windows':>7}")
    lines = [head, "-" * len(head)]
    for i, r in enumerate(rows, 1):
        if r.error:
            lines.append(f"{i:>4} {r.predictor:>6} {r.dt:>6.3f} {r.T:>5} {r.t_ini:>5} {r.N:>4} "
                         f"{r.N * r.dt:>7.2f}  not fitted: {r.error[:70]}")
            continue
        lines.append(f"{i:>4} {r.predictor:>6} {r.dt:>6.3f} {r.T:>5} {r.t_ini:>5} {r.N:>4} "
                     f"{r.N * r.dt:>7.2f} {1e3 * r.score:>12.3f} {1e3 * r.rms:>8.3f} "
                     f"{1e3 * r.final_rms:>8.3f} {r.cond:>9.2e} {r.noncausality:>7.3f} "
                     f"{r.windows:>7}")
    return "\n".join(lines)
