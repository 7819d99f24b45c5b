"""Building G from several collection episodes, and scoring it on held-out data (pure math).

Episodes are separate walks, so one Hankel matrix must not run across their seams: the
Hankel columns of each episode are built apart and placed side by side (a *mosaic* Hankel
matrix, as in the fundamental lemma for multiple trajectories), then
G is estimated from it by the predictor of :attr:`FitSpec.predictor` (:mod:`core.predictors`;
the paper's ``G = Y_f Phi^T (Phi Phi^T + lambda I)^-1`` by default, Cholesky route or the
truncated SVD pseudo-inverse when the Gram matrix is too ill-conditioned).

The T samples of a fit are shared evenly by the episodes (each contributes the first
``T / n_episodes`` samples of its walk); everything after that in each episode is held out.
The held-out score is the N-step prediction error of every window of depth T_ini + N of the
held-out parts: eta_N predicted from (mu_ini, eta_ini, mu_N) against the recorded eta_N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import DataError, NotPersistentlyExciting
from core.hankel import numerical_rank
from core.hyper import Hyperparameters, check_fit_fields
from core.model import DataDrivenModel, split_hankel
from core.predictors import (
    HankelData,
    PredictorSpec,
    fit_predictor,
    future_hankel,
    noncausality,
)
from sim.collect import Samples


@dataclass(frozen=True)
class FitSpec:
    """Hyperparameters of one fit of G (paper, section IV-A): the fit's share of
    :class:`core.hyper.Hyperparameters`, validated by the same rules (:meth:`of` builds one)."""

    T: int = 400
    """Number of data samples shared by the episodes [samples]."""
    t_ini: int = 10
    """Past window T_ini [samples]."""
    N: int = 20
    """Prediction horizon [samples]."""
    dt: float = 0.02
    """Sample spacing [s]."""
    ridge: float = 1e-4
    """Relative ridge (lambda = ridge * trace(Phi Phi^T) / rows) [-]. 1e-4 (was 1e-8) chosen on
    tuning models 100-102 by ``scripts/tune_ddpc.py`` (docs/eval/ddpc_tuning.md): with 1e-8
    DDPC fell on model 102 at 0.16 and 0.19 m/s 1.5 s after planning started (pinv, causal
    and the excitation alike); with 1e-4 it walked all 6 runs. Re-checked on the plant with
    the mechanics (models 100-107, 16 walks, docs/eval/ddpc_tuning.md): 1e-4 with the
    collections' 2 mm excitation walked 16 of 16 (1e-8 and 1e-6 fell at the first planned
    touchdown, 16 and 8 of 16), although 1e-4 gives G a small wrong-signed CoP authority."""
    predictor: str = "pinv"
    """How G is estimated from the data, one of :data:`core.predictors.PREDICTORS` (the
    paper's pseudo-inverse by default) [-]."""
    order: int | None = None
    """SPC only: rank kept in the past part (None: its numerical rank) [-]."""

    def __post_init__(self) -> None:
        check_fit_fields(self.T, self.t_ini, self.N, self.dt, self.ridge)  # Hyperparameters' rules
        self.predictor_spec()  # unknown names and bad orders fail here

    @classmethod
    def of(cls, h: Hyperparameters, predictor: str = "pinv") -> FitSpec:
        """The fit quantities of a planner's hyperparameter set (same names, same values),
        with a predictor."""
        return cls(T=h.T, t_ini=h.t_ini, N=h.N, dt=h.dt, ridge=h.ridge, predictor=predictor)

    def predictor_spec(self) -> PredictorSpec:
        """The :class:`core.predictors.PredictorSpec` of this fit."""
        return PredictorSpec(self.predictor, ridge=self.ridge, order=self.order)

    @classmethod
    def from_dict(cls, d: dict) -> FitSpec:
        """Inverse of :meth:`as_dict`; reads snapshots written before the predictor family
        (``causal: true`` is the causal predictor)."""
        d = dict(d)
        if d.pop("causal", False) and "predictor" not in d:
            d["predictor"] = "causal"
        return cls(**d)

    @property
    def depth(self) -> int:
        """Hankel depth L = T_ini + N [samples]."""
        return self.t_ini + self.N

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"T": self.T, "t_ini": self.t_ini, "N": self.N, "dt": self.dt,
                "ridge": self.ridge, "predictor": self.predictor, "order": self.order}


@dataclass(frozen=True)
class PredictionError:
    """N-step prediction error of G on held-out windows."""

    rms: float
    """Root mean square over all windows, horizon points and the 6 outputs [m]."""
    rms_xy: float
    """RMS over the x and y outputs only (z is planned but not tracked) [m]."""
    max_abs: float
    """Largest absolute error [m]."""
    final_rms: float
    """RMS at the last horizon point only [m]."""
    windows: int
    """Number of held-out windows scored [-]."""


@dataclass(frozen=True)
class FitReport:
    """A fitted G with the facts ``ddpc fit`` reports."""

    model: DataDrivenModel
    """The fitted model."""
    spec: FitSpec
    """The hyperparameters of the fit."""
    input_rank: int
    """Rank of the input rows [U_p; U_f] of the mosaic Hankel matrix [-]."""
    input_rows: int
    """Rows of [U_p; U_f], m*L: the rank persistency of excitation needs [-]."""
    phi_rank: int
    """Rank of Phi = [U_p; Y_p; U_f] [-]."""
    phi_rows: int
    """Rows of Phi [-]."""
    cond: float
    """sigma_max / sigma_rank of Phi [-]."""
    columns: int
    """Hankel columns used (all episodes) [-]."""
    samples_per_episode: tuple[int, ...]
    """Samples each episode gave to the fit [-]."""
    holdout: PredictionError | None
    """Held-out prediction error (None when no held-out window is left)."""
    noncausality: float = 0.0
    """Non-causality ratio of G (:func:`core.predictors.noncausality`): the share of its
    CoP-to-CoM weights on CoP samples *after* the CoM they predict [-]."""

    @property
    def authority(self) -> CopAuthority:
        """CoM response of G to a CoP shift against the LIP's."""
        return cop_authority(self.model, self.spec.dt)

    def summary(self) -> dict:
        """JSON-ready summary (diagnostics and errors, not G itself)."""
        h = self.holdout
        return {
            "method": self.model.method, "input_rank": self.input_rank,
            "input_rows": self.input_rows, "phi_rank": self.phi_rank,
            "phi_rows": self.phi_rows, "cond": self.cond, "columns": self.columns,
            "predictor": self.spec.predictor, "noncausality": self.noncausality,
            "samples_per_episode": list(self.samples_per_episode),
            "cop_authority": self.authority.as_dict(),
            "holdout": None if h is None else {
                "rms": h.rms, "rms_xy": h.rms_xy, "max_abs": h.max_abs,
                "final_rms": h.final_rms, "windows": h.windows},
        }


def split_samples(records: list[Samples], T: int, depth: int,
                  holdout_after: float | None = None) -> tuple[list[Samples], list[Samples]]:
    """Shares T samples evenly over the episodes; the rest of each episode is held out.

    Args:
        records: The episodes on one dt grid.
        T: Samples of the fit [samples].
        depth: T_ini + N [samples].
        holdout_after: Start the held-out part this long after each episode's first sample
            (default: right after its share of T); lets fits with different T be scored on
            the same data [s].

    Raises:
        DataError: No episodes, mixed dt, or too few samples for T.
    """
    if not records:
        raise DataError("no collection episodes given; record some with `ddpc collect`")
    dts = sorted({round(r.dt, 9) for r in records})
    if len(dts) > 1:
        raise DataError(f"episodes have mixed dt {dts} s; resample all at one dt", dt=dts)
    total = sum(r.n for r in records)
    if total < T:
        raise DataError(f"the episodes hold {total} samples at dt={records[0].dt:g} s but "
                        f"T={T} are needed; collect longer or more walks or lower T",
                        samples=total, T=T)
    share = [T // len(records) + (1 if i < T % len(records) else 0)
             for i in range(len(records))]
    short = [r.source or str(i) for i, (r, s) in enumerate(zip(records, share, strict=True))
             if r.n < s]
    if short:
        raise DataError(f"episodes {short} are shorter than their share of T={T} "
                        f"({share[0]} samples each); collect longer walks or lower T", T=T)
    small = [r.source or str(i) for i, (r, s) in enumerate(zip(records, share, strict=True))
             if s < depth]
    if small:
        raise DataError(f"T={T} over {len(records)} episodes leaves fewer than T_ini+N={depth} "
                        f"samples for episodes {small}; raise T or shorten T_ini/N", T=T)
    train = [r.slice(0, s) for r, s in zip(records, share, strict=True)]
    if holdout_after is not None:
        start = math.ceil(holdout_after / records[0].dt - 1e-9)
        if start < max(share):
            raise DataError(f"holdout_after={holdout_after:g} s overlaps the training samples "
                            f"({max(share)} per episode)")
        share = [start] * len(records)
    held = [r.slice(s, r.n) for r, s in zip(records, share, strict=True) if r.n - s >= depth]
    return train, held


def _mosaic(records: list[Samples], t_ini: int, N: int) -> tuple[np.ndarray, int]:
    blocks = [split_hankel(r.u, r.y, t_ini, N) for r in records]
    return np.hstack([b.W for b in blocks]), blocks[0].rows


def _require_excitation(phi: np.ndarray, m: int, t_ini: int, N: int) -> int:
    """Rank of the input rows; raises NotPersistentlyExciting when short."""
    p_rows = phi.shape[0] - m * (t_ini + N)
    rows_u = np.vstack([phi[: m * t_ini], phi[m * t_ini + p_rows:]])
    s = np.linalg.svd(rows_u, compute_uv=False)
    rank = numerical_rank(s, rows_u.shape)
    if rank < rows_u.shape[0]:
        raise NotPersistentlyExciting(
            f"the collected CoP data is not persistently exciting: the input Hankel rows have "
            f"rank {rank} < m*L = {rows_u.shape[0]} (L = T_ini+N = {t_ini + N}); collect at "
            "more step lengths, walk longer, raise T or shorten T_ini/N",
            rank=rank, required=rows_u.shape[0], columns=rows_u.shape[1])
    return rank


def fit_episodes(records: list[Samples], spec: FitSpec,
                 holdout_after: float | None = None) -> FitReport:
    """Fits G on the first T samples (shared by the episodes) and scores the rest.

    Args:
        records: The episodes resampled at ``spec.dt``.
        spec: The hyperparameters.
        holdout_after: See :func:`split_samples` [s].

    Raises:
        DataError: Mixed dt, dt not matching ``spec.dt``, too few samples.
        NotPersistentlyExciting: The input rows of the Hankel data are rank-deficient.
        ConfigError: Bad hyperparameters.
    """
    if records and abs(records[0].dt - spec.dt) > 1e-9:
        raise DataError(f"samples are at dt={records[0].dt:g} s but the fit asks for "
                        f"dt={spec.dt:g} s; resample at the fit's dt", dt=records[0].dt)
    train, held = split_samples(records, spec.T, spec.depth, holdout_after)
    W, rows = _mosaic(train, spec.t_ini, spec.N)
    phi, yf = W[:rows], W[rows:]
    m, p = train[0].u.shape[1], train[0].y.shape[1]
    if phi.shape[1] < rows:
        raise DataError(f"{phi.shape[1]} Hankel columns for {rows} regressor rows: G would be "
                        f"underdetermined; raise T (need about {rows + len(train) * spec.depth})"
                        " or shorten T_ini/N", columns=phi.shape[1], rows=rows)
    input_rank = _require_excitation(phi, m, spec.t_ini, spec.N)
    s = np.linalg.svd(phi, compute_uv=False)
    rank = numerical_rank(s, phi.shape)
    data = HankelData(phi, yf, m, p, spec.t_ini, spec.N, _instruments(train, spec))
    fit = fit_predictor(data, spec.predictor_spec())
    model = DataDrivenModel(G=fit.G, t_ini=spec.t_ini, horizon=spec.N, m=m, p=p,
                            method=fit.method, ridge=spec.ridge, samples=spec.T)
    return FitReport(
        model=model, spec=spec, input_rank=input_rank, input_rows=m * spec.depth,
        phi_rank=rank, phi_rows=rows, cond=float(s[0] / s[rank - 1]), columns=phi.shape[1],
        samples_per_episode=tuple(r.n for r in train),
        holdout=prediction_error(model, held) if held else None,
        noncausality=noncausality(fit.G, m, p, spec.t_ini, spec.N),
    )


def _instruments(records: list[Samples], spec: FitSpec) -> np.ndarray | None:
    """The future instrument rows of the mosaic (iv only; None when not needed)."""
    if spec.predictor != "iv":
        return None
    missing = [r.source or str(i) for i, r in enumerate(records) if r.w is None]
    if missing:
        raise DataError(f"the iv predictor needs the excitation record of every episode; "
                        f"{missing} have none (collect with excitation, or use another "
                        "predictor)", episodes=missing)
    return np.hstack([future_hankel(r.w, spec.t_ini, spec.N) for r in records])


def prediction_error(model: DataDrivenModel, records: list[Samples]) -> PredictionError:
    """N-step prediction error of ``model`` over every window of ``records``.

    Raises:
        DataError: No record is long enough for one window.
    """
    L = model.t_ini + model.horizon
    usable = [r for r in records if r.n >= L]
    if not usable:
        raise DataError(f"no held-out record has the T_ini+N={L} samples one window needs")
    W, rows = _mosaic(usable, model.t_ini, model.horizon)
    err = model.G @ W[:rows] - W[rows:]  # (p*N, windows)
    p, N = model.p, model.horizon
    e3 = err.reshape(N, p, -1)
    xy = e3[:, [i for i in range(p) if i % 3 != 2], :]
    return PredictionError(
        rms=float(np.sqrt(np.mean(err**2))),
        rms_xy=float(np.sqrt(np.mean(xy**2))),
        max_abs=float(np.abs(err).max()),
        final_rms=float(np.sqrt(np.mean(e3[-1] ** 2))),
        windows=int(err.shape[1]),
    )


@dataclass(frozen=True)
class CopAuthority:
    """How far G moves the CoM for a held CoP shift, against the LIP (a plausibility check).

    A CoP held 1 cm further along an axis (in both foot frames) over the horizon moves the
    CoM, at the last horizon point, by ``g_x``/``g_y`` according to G and by ``lip`` for a
    linear inverted pendulum of height ``z`` (the same for x and y). The last predicted CoM
    has seen N-1 held intervals (the CoP of a sample acts after it), so the LIP value is
    c((N-1) dt) = 0.01 (1 - cosh(omega (N-1) dt)), exact for a held CoP. For the CoM dynamics
    the planner relies on, G should be near the LIP and of its sign (negative: the CoM is
    pushed away from the CoP).
    """

    g_x: float
    """CoM x change from G at the horizon end [m per 1 cm of CoP]."""
    g_y: float
    """CoM y change from G at the horizon end [m per 1 cm of CoP]."""
    lip: float
    """The same for the LIP [m per 1 cm of CoP]."""
    z: float
    """LIP height used [m]."""

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"g_x": self.g_x, "g_y": self.g_y, "lip": self.lip, "z": self.z}


def cop_authority(model: DataDrivenModel, dt: float, z: float = 0.82) -> CopAuthority:
    """CoM response of G and of the LIP to a held 1 cm CoP shift (see :class:`CopAuthority`).

    Raises:
        DataError: The model is not the (mu in R^4, eta in R^6) representation.
    """
    if (model.m, model.p) != (4, 6):
        raise DataError(f"cop_authority needs m=4, p=6, got m={model.m}, p={model.p}")
    N = model.horizon
    out = []
    for axis in (0, 1):
        du = np.zeros((N, 4))
        du[:, axis] = du[:, 2 + axis] = 0.01
        dy = (model.G_u @ du.ravel()).reshape(N, 6)
        out.append(float(dy[-1, axis]))
    w = math.sqrt(9.81 / z)
    lip = 0.01 * (1.0 - math.cosh(w * (N - 1) * dt))  # c(t) for a held CoP step, from rest
    return CopAuthority(out[0], out[1], lip, z)
