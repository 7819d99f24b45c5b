"""The predictor family: one interface from Hankel data to the N-step predictor G.

Every predictor is linear, eta_N = G [mu_ini; eta_ini; mu_N], so each plugs into the same DDPC
QP; they differ in how G is estimated from the data W = [U_p; Y_p; U_f; Y_f] (regressor
Phi = [U_p; Y_p; U_f]):

* ``pinv`` (the paper, eq. 5): G = Y_f Phi^+, with a relative ridge. Every predicted output
  is regressed on the *whole* planned input, inputs after it included.
* ``causal``: block lower-triangular least squares (:mod:`core.causal`): eta_k on the past
  and mu_0..mu_k only (mu_k is the CoP averaged over the interval that ends at eta_k).
* ``gamma``: gamma-DDPC (Breschi, Chiuso, Formentin, "Data-driven predictive control in a
  stochastic setting: a unified framework", Automatica 2023): the LQ decomposition of
  [Z_p; U_f; Y_f] with gamma_3 = 0 (:mod:`core.subspace`). With exact inverses it is the
  least-squares predictor; the LQ never forms Phi Phi^T, so the conditioning is not squared.
* ``spc``: subspace predictive control (Favoreel, De Moor, Van Overschee 1999): least squares,
  then the past part reduced to its ``order`` leading singular directions (:mod:`core.subspace`).
* ``iv``: instrumental variables (two-stage least squares) for closed-loop data
  (:mod:`core.iv`): the future inputs are instrumented by an exogenous signal (the collection's
  excitation), which the feedback does not correlate with the noise.

On closed-loop data the future inputs depend on past noise through the feedback, so least
squares (pinv, gamma, spc) is biased: it learns how the loop *did* move the CoP, not what a
planned CoP *does*. ``causal`` removes the part of that bias that comes from inputs after each
output; ``iv`` removes it all when the instruments are exogenous. On noise-free LTI data they
all give the same predictions (``tests/test_core_predictors.py``).

Pure numerics: no files, no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError, DataError
from core.lsq import gram_upper, solve_gram

__all__ = [
    "PREDICTORS",
    "HankelData",
    "PredictorFit",
    "PredictorSpec",
    "fit_predictor",
    "future_hankel",
    "hankel_data",
    "noncausality",
]

PREDICTORS = ("pinv", "causal", "gamma", "iv", "spc", "arx")
"""Names of the predictors, the paper's first (the default)."""


@dataclass(frozen=True)
class PredictorSpec:
    """Which predictor and its settings."""

    name: str = "pinv"
    """One of :data:`PREDICTORS` [-]."""
    ridge: float = 1e-8
    """Relative ridge of the least-squares solves, lambda = ridge * trace(Phi Phi^T) / rows
    (pinv, causal, spc, iv; gamma uses exact inverses and the rank cut-off ``rcond``) [-]."""
    feedthrough: bool = True
    """causal: eta_k may depend on mu_k (the CoP averaged over the interval ending at eta_k's
    time acts inside it); False: on mu_0..mu_{k-1} only [-]."""
    order: int | None = None
    """spc: rank kept in the past part (the system order); None: its numerical rank [-]."""
    rcond: float | None = None
    """Relative singular-value cut-off of the pseudo-inverses (None: rows * eps) [-]."""
    chol_rcond: float = 1e-14
    """Smallest LAPACK reciprocal condition estimate accepted by Cholesky routes [-]."""

    def __post_init__(self) -> None:
        if self.name not in PREDICTORS:
            raise ConfigError(f"unknown predictor {self.name!r}; use one of "
                              f"{', '.join(PREDICTORS)}", field="predictor")
        if not (math.isfinite(self.ridge) and self.ridge >= 0):
            raise ConfigError(f"ridge must be finite and >= 0, got {self.ridge}", field="ridge")
        if self.order is not None and (not isinstance(self.order, int) or self.order < 1):
            raise ConfigError(f"order must be a positive integer or None, got {self.order!r}",
                              field="order")


@dataclass(frozen=True)
class HankelData:
    """The Hankel data of one fit (columns may come from several episodes side by side)."""

    phi: np.ndarray
    """(rows, cols) regressor [U_p; Y_p; U_f], rows = (m+p) T_ini + m N [m]."""
    yf: np.ndarray
    """(p N, cols) future outputs Y_f [m]."""
    m: int
    """Input dimension [-]."""
    p: int
    """Output dimension [-]."""
    t_ini: int
    """Past window [samples]."""
    N: int
    """Horizon [samples]."""
    instruments: np.ndarray | None = None
    """(q N, cols) future part of the instrument signal's Hankel matrix (iv only) [-]."""

    def __post_init__(self) -> None:
        rows = (self.m + self.p) * self.t_ini + self.m * self.N
        cols = self.phi.shape[1]
        if self.phi.shape[0] != rows or self.yf.shape != (self.p * self.N, cols):
            raise DataError(f"Hankel data {self.phi.shape} / {self.yf.shape} do not match m="
                            f"{self.m}, p={self.p}, T_ini={self.t_ini}, N={self.N}")
        z = self.instruments
        if z is not None and (z.ndim != 2 or z.shape[1] != cols or z.shape[0] % self.N):
            raise DataError(f"instruments {z.shape} must be (q*N, {cols})")

    @property
    def n_past(self) -> int:
        """Rows of [U_p; Y_p] [-]."""
        return (self.m + self.p) * self.t_ini

    def lam(self, ridge: float, gram: np.ndarray | None = None) -> float:
        """Absolute ridge lambda = ridge * trace(Phi Phi^T) / rows [m^2]."""
        tr = float(np.trace(gram)) if gram is not None else float(np.einsum("ij,ij->", self.phi,
                                                                              self.phi))
        return ridge * tr / self.phi.shape[0]


@dataclass(frozen=True)
class PredictorFit:
    """A fitted G and how it was obtained."""

    G: np.ndarray
    """(p N, rows) prediction matrix [-]."""
    method: str
    """Route taken: "cholesky"/"svd" (pinv), "causal", "gamma", "spc", "iv" [-]."""
    gram_upper: np.ndarray | None = None
    """Phi Phi^T (upper triangle), when the route formed it [m^2]."""


def future_hankel(w: np.ndarray, t_ini: int, N: int) -> np.ndarray:
    """(q N, T - L + 1) future block rows of the Hankel matrix of a (T, q) signal w, with
    the columns of :func:`core.lsq.split_hankel` (L = T_ini + N) [-]."""
    w = np.asarray(w, dtype=float)
    L = t_ini + N
    cols = w.shape[0] - L + 1
    win = np.lib.stride_tricks.sliding_window_view(w, (L, w.shape[1]))[:, 0]
    return np.ascontiguousarray(win[:, t_ini:].reshape(cols, -1).T)


def hankel_data(u: np.ndarray, y: np.ndarray, t_ini: int, N: int,
                w: np.ndarray | None = None) -> HankelData:
    """The Hankel data of one record (and of its instrument signal ``w``, (T, q))."""
    from core.lsq import split_hankel

    b = split_hankel(np.asarray(u, float), np.asarray(y, float), t_ini, N)
    z = None if w is None else future_hankel(w, t_ini, N)
    return HankelData(b.phi, b.yf, u.shape[1], y.shape[1], t_ini, N, z)


def fit_predictor(data: HankelData, spec: PredictorSpec | None = None) -> PredictorFit:
    """Fits the predictor ``spec.name`` on ``data``.

    Raises:
        DataError: The data cannot determine it (e.g. iv without instruments).
        NotPersistentlyExciting: The inputs do not excite the fit.
    """
    spec = spec or PredictorSpec()
    return _ROUTES[spec.name](data, spec)


def _pinv(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    """G = Y_f Phi^T (Phi Phi^T + lambda I)^-1 by Cholesky; the truncated SVD pseudo-inverse
    when the Gram matrix is too ill-conditioned (noise-free, rank-deficient data)."""
    gram = gram_upper(data.phi)
    lam = data.lam(spec.ridge, gram)
    cross_t = np.asfortranarray(data.phi @ data.yf.T)
    G = solve_gram(gram, cross_t, lam, spec.chol_rcond, lower_is_zero=True)
    if G is not None:
        return PredictorFit(G, "cholesky", gram)
    return PredictorFit(pinv_solve(data.phi, data.yf, lam, spec.rcond), "svd", gram)


def pinv_solve(phi: np.ndarray, yf: np.ndarray, lam: float, rcond: float | None) -> np.ndarray:
    """Y_f Phi^+ by the truncated SVD (ridge-damped by ``lam``) [-]."""
    from core.hankel import numerical_rank

    U, s, Vt = np.linalg.svd(phi, full_matrices=False)
    r = numerical_rank(s, phi.shape, rcond)
    inv = s[:r] / (s[:r] ** 2 + lam)
    return np.ascontiguousarray((yf @ Vt[:r].T) * inv @ U[:, :r].T)


def _causal(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    from core.causal import causal_fit

    gram = gram_upper(data.phi)
    G = causal_fit(data.phi, data.yf, gram, data.lam(spec.ridge, gram), data.m, data.p,
                   data.t_ini, data.N, spec.feedthrough, spec.rcond)
    return PredictorFit(G, "causal", gram)


def _gamma(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    from core.subspace import gamma_ddpc

    return PredictorFit(gamma_ddpc(data, spec.rcond), "gamma")


def _spc(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    from core.subspace import spc

    fit = _pinv(data, spec)
    return PredictorFit(spc(fit.G, data, spec.order, spec.rcond), "spc", fit.gram_upper)


def _iv(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    from core.iv import iv_fit

    return PredictorFit(iv_fit(data, spec.ridge, spec.rcond), "iv")


def _arx(data: HankelData, spec: PredictorSpec) -> PredictorFit:
    from core.causal import closed_loop_fit

    G = closed_loop_fit(data.phi, data.yf, data.lam(spec.ridge), data.m, data.p, data.t_ini,
                        data.N)
    return PredictorFit(G, "arx")


_ROUTES: dict[str, Callable[[HankelData, PredictorSpec], PredictorFit]] = {
    "pinv": _pinv, "causal": _causal, "gamma": _gamma, "iv": _iv, "spc": _spc, "arx": _arx,
}


def noncausality(G: np.ndarray, m: int, p: int, t_ini: int, N: int) -> float:
    """Non-causality ratio of G: ||weights of eta_k on mu_j, j > k||_F / ||G_u||_F [-].

    0 for a causal predictor; the physical system cannot respond to a CoP that comes after
    the CoM it predicts (mu_k itself acts inside the interval ending at eta_k: counted as
    causal).
    """
    n_past = (m + p) * t_ini
    Gu = np.asarray(G)[:, n_past:]
    total = float(np.linalg.norm(Gu))
    if total == 0.0:
        return 0.0
    upper = sum(float(np.sum(Gu[p * k : p * (k + 1), m * (k + 1) :] ** 2)) for k in range(N))
    return math.sqrt(upper) / total
