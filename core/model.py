"""The data-driven model G of the paper (eq. 5): eta_N = G [mu_ini; eta_ini; mu_N].

With ``Phi = [U_p; Y_p; U_f]`` built from Hankel matrices of depth L = T_ini + N,
``G = Y_f Phi^+``. Two numerically different routes give the same G:

* ``"cholesky"``: G = (Y_f Phi^T)(Phi Phi^T + lambda I)^-1 through a Cholesky factor of the Gram
  matrix. Fast (one SYRK, one GEMM, one factorisation), exact when Phi has full row rank and the
  Gram matrix is well conditioned.
* ``"svd"``: the truncated pseudo-inverse from the SVD of Phi. Slower; exact also for
  rank-deficient Phi, which is the normal case on noise-free data (Y_p is then linearly
  dependent on the other rows).

``method="auto"`` takes the Cholesky route when LAPACK's condition estimate of the Gram matrix
is above ``chol_rcond`` and the SVD route otherwise; the route taken is reported in
:attr:`DataDrivenModel.method`, never hidden.

Ridge regularisation (``ridge`` > 0) replaces the pseudo-inverse by
``Phi^T (Phi Phi^T + lambda I)^-1`` with ``lambda = ridge * trace(Phi Phi^T) / rows``: it
damps directions poorly represented in the data (noise) at the price of a bias of relative size
about ``lambda / sigma_i^2`` on each singular direction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from core.errors import ConfigError, DataError, NotPersistentlyExciting
from core.hankel import as_signal
from core.lsq import (
    HankelBlocks,
    ModelDiagnostics,
    diagnostics_from,
    gram_upper,
    solve_gram,
    solve_svd,
    split_hankel,
)

__all__ = [
    "DataDrivenModel",
    "FitMethod",
    "HankelBlocks",
    "ModelDiagnostics",
    "gram_upper",
    "solve_gram",
    "split_hankel",
]

FitMethod = Literal["auto", "cholesky", "svd"]


@dataclass(frozen=True, eq=False)
class DataDrivenModel:
    """A fitted data-driven N-step predictor eta_N = G [mu_ini; eta_ini; mu_N].

    Stacking is time-major: ``mu_ini`` flattens (T_ini, m) row by row, and so on.
    Build it with :meth:`fit`; the constructor is for already computed matrices.
    """

    G: np.ndarray
    """(p*N, (m+p)*T_ini + m*N) prediction matrix [-]."""
    t_ini: int
    """Past window T_ini [samples]."""
    horizon: int
    """Prediction horizon N [samples]."""
    m: int
    """Input dimension (4 for the CoP representation) [-]."""
    p: int
    """Output dimension (6 for the CoM representation) [-]."""
    method: str = "given"
    """Route that produced G: "cholesky", "svd" (pinv), another predictor's name
    (:data:`core.predictors.PREDICTORS`), "online" or "given"."""
    ridge: float = 0.0
    """Relative ridge used in the fit [-]."""
    samples: int = 0
    """Number of data samples T used [-]."""
    gram_upper: np.ndarray | None = field(default=None, repr=False)
    """Phi Phi^T without ridge, upper triangle only (the rest is undefined) [m^2]."""
    _diag: list = field(default_factory=list, repr=False)
    """Cache of the diagnostics (computed on first use) [-]."""

    def __post_init__(self) -> None:
        G = np.asarray(self.G, dtype=float)
        cols = (self.m + self.p) * self.t_ini + self.m * self.horizon
        if G.shape != (self.p * self.horizon, cols):
            raise DataError(
                f"G must have shape ({self.p * self.horizon}, {cols}) for m={self.m}, "
                f"p={self.p}, T_ini={self.t_ini}, N={self.horizon}; got {G.shape}",
                shape=G.shape,
            )
        if not np.isfinite(G).all():
            raise DataError("G contains NaN/inf; refit from finite, exciting data")
        G.setflags(write=False)
        object.__setattr__(self, "G", G)

    # ----------------------------------------------------------------- construction
    @classmethod
    def fit(
        cls,
        u: object,
        y: object,
        t_ini: int,
        horizon: int,
        ridge: float = 0.0,
        method: FitMethod = "auto",
        chol_rcond: float = 1e-14,
        rcond: float | None = None,
        lam: float | None = None,
        predictor: str = "pinv",
        w: object | None = None,
    ) -> DataDrivenModel:
        """Fits G from one input/output record, by default G = Y_f [U_p; Y_p; U_f]^+.

        Args:
            u: Inputs, shape (T, m) (the CoP representation mu, m = 4) [m].
            y: Outputs, shape (T, p) (the CoM representation eta, p = 6) [m].
            t_ini: Past window T_ini [samples].
            horizon: Prediction horizon N [samples].
            ridge: Relative ridge (>= 0); lambda = ridge * trace(Phi Phi^T) / rows [-].
            method: "auto", "cholesky" or "svd" (see the module docstring).
            chol_rcond: Smallest LAPACK reciprocal condition estimate of the Gram matrix
                accepted by the Cholesky route [-].
            rcond: Relative singular-value cut-off of the SVD route (default rows*eps) [-].
            lam: Absolute ridge lambda overriding ``ridge`` (as kept by
                :class:`core.online.OnlineModel`) [m^2].
            predictor: One of :data:`core.predictors.PREDICTORS` ("pinv": the paper's, with
                ``method``; the others through :func:`core.predictors.fit_predictor`).
            w: Instrument signal, shape (T, q), for the "iv" predictor [-].

        Returns:
            The fitted model.

        Raises:
            DataError: Bad shapes, NaN/inf, mismatched lengths or too few samples.
            NotPersistentlyExciting: The input part of Phi lacks full row rank.
            ConfigError: Bad t_ini, horizon, ridge or method; or "cholesky" requested on a
                Gram matrix too ill-conditioned for it.
        """
        ua, ya = _validate_record(u, y, t_ini, horizon, ridge, method)
        m, p = ua.shape[1], ya.shape[1]
        _require_columns(ua.shape[0], m, t_ini + horizon)
        blocks = split_hankel(ua, ya, t_ini, horizon)
        gram = gram_upper(blocks.phi)
        if lam is None:
            lam = ridge * float(np.trace(gram)) / blocks.rows
        elif not (np.isfinite(lam) and lam >= 0.0):
            raise ConfigError(f"lam must be finite and >= 0, got {lam}", field="lam")
        if predictor != "pinv":
            return cls._fit_other(blocks, gram, lam, ua, ya, t_ini, horizon, ridge, rcond,
                                  predictor, w)
        G = None
        if method in ("auto", "cholesky"):
            cross_t = (blocks.yf @ blocks.phi.T).T  # Phi Y_f^T, F-contiguous
            G = solve_gram(gram, cross_t, lam, chol_rcond, lower_is_zero=True)
            if G is None and method == "cholesky":
                raise ConfigError(
                    "the Gram matrix is too ill-conditioned for the Cholesky route (the data "
                    "are likely noise-free/rank-deficient); use method='svd' or ridge > 0",
                    chol_rcond=chol_rcond,
                )
        used = "cholesky" if G is not None else "svd"
        diag: list = []
        if G is None:
            G, d = solve_svd(blocks, lam, rcond, m, t_ini, horizon)
            diag.append(d)
        return cls(
            G=G,
            t_ini=t_ini,
            horizon=horizon,
            m=m,
            p=p,
            method=used,
            ridge=ridge,
            samples=ua.shape[0],
            gram_upper=gram,
            _diag=diag,
        )

    @classmethod
    def _fit_other(cls, blocks, gram, lam, ua, ya, t_ini, horizon, ridge, rcond, predictor, w
                   ) -> DataDrivenModel:
        from core.predictors import HankelData, PredictorSpec, fit_predictor, future_hankel

        z = None
        if w is not None:
            wa = as_signal(w, "w")
            if wa.shape[0] != ua.shape[0]:
                raise DataError(f"w must have the {ua.shape[0]} samples of u, got {wa.shape[0]}")
            z = future_hankel(wa, t_ini, horizon)
        m, p = ua.shape[1], ya.shape[1]
        data = HankelData(blocks.phi, blocks.yf, m, p, t_ini, horizon, z)
        rel = lam * blocks.rows / float(np.trace(gram)) if np.trace(gram) > 0 else 0.0
        fit = fit_predictor(data, PredictorSpec(predictor, ridge=rel, rcond=rcond))
        return cls(G=fit.G, t_ini=t_ini, horizon=horizon, m=m, p=p, method=fit.method,
                   ridge=ridge, samples=ua.shape[0], gram_upper=gram)

    # ----------------------------------------------------------------- use
    @property
    def n_past(self) -> int:
        """Length of the stacked past [mu_ini; eta_ini], (m+p)*T_ini [-]."""
        return (self.m + self.p) * self.t_ini

    @property
    def G_past(self) -> np.ndarray:
        """(p*N, (m+p)*T_ini) block of G acting on [mu_ini; eta_ini]."""
        return self.G[:, : self.n_past]

    @property
    def G_u(self) -> np.ndarray:
        """(p*N, m*N) block of G acting on mu_N (eta_N is affine in mu_N through it)."""
        return self.G[:, self.n_past :]

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of G."""
        return self.G.shape  # type: ignore[return-value]

    def past_vector(self, u_ini: object, y_ini: object) -> np.ndarray:
        """Validated, stacked [mu_ini; eta_ini] of length (m+p)*T_ini."""
        ui = _check_block(u_ini, (self.t_ini, self.m), "u_ini")
        yi = _check_block(y_ini, (self.t_ini, self.p), "y_ini")
        return np.concatenate([ui.ravel(), yi.ravel()])

    def predict(self, u_ini: object, y_ini: object, u_future: object) -> np.ndarray:
        """Predicted outputs eta_N for a past window and a future input sequence.

        Args:
            u_ini: Past inputs, shape (T_ini, m).
            y_ini: Past outputs, shape (T_ini, p).
            u_future: Future inputs, shape (N, m).

        Returns:
            Predicted outputs, shape (N, p).

        Raises:
            DataError: Wrong shapes or non-finite values.
        """
        z = self.past_vector(u_ini, y_ini)
        uf = _check_block(u_future, (self.horizon, self.m), "u_future")
        out = self.G_past @ z + self.G_u @ uf.ravel()
        return out.reshape(self.horizon, self.p)

    def diagnostics(self) -> ModelDiagnostics:
        """Rank and condition number of Phi (from the SVD, or the Gram eigenvalues)."""
        if not self._diag:
            if self.gram_upper is None:
                raise DataError("this model carries no Gram matrix; diagnostics need fit()")
            ev = np.linalg.eigvalsh(self.gram_upper, UPLO="U")[::-1]
            s = np.sqrt(np.clip(ev, 0.0, None))
            self._diag.append(diagnostics_from(s, (s.size, self.samples)))
        return self._diag[0]

    @property
    def rank(self) -> int:
        """Numerical rank of Phi [-]."""
        return self.diagnostics().rank

    @property
    def cond(self) -> float:
        """Condition number of Phi [-] (inf when rank-deficient)."""
        return self.diagnostics().cond


# --------------------------------------------------------------------- helpers
def _validate_record(
    u: object, y: object, t_ini: int, horizon: int, ridge: float, method: str
) -> tuple[np.ndarray, np.ndarray]:
    for name, val in (("t_ini", t_ini), ("horizon", horizon)):
        if not isinstance(val, int | np.integer) or val < 1:
            raise ConfigError(f"{name} must be a positive integer, got {val!r}", field=name)
    if not (np.isfinite(ridge) and ridge >= 0.0):
        raise ConfigError(f"ridge must be finite and >= 0, got {ridge}", field="ridge")
    if method not in ("auto", "cholesky", "svd"):
        raise ConfigError(
            f"method must be 'auto', 'cholesky' or 'svd', got {method!r}", field="method"
        )
    ua = as_signal(u, "u")
    ya = as_signal(y, "y")
    if ua.shape[0] != ya.shape[0]:
        raise DataError(
            f"u and y must have the same number of samples, got {ua.shape[0]} and {ya.shape[0]}",
            u_samples=ua.shape[0],
            y_samples=ya.shape[0],
        )
    return ua, ya


def _require_columns(T: int, m: int, depth: int) -> None:
    cols = T - depth + 1
    need = m * depth
    if cols < need:
        raise NotPersistentlyExciting(
            f"{T} samples give {max(cols, 0)} Hankel columns, fewer than the {need} needed for "
            f"an input of dimension {m} to be persistently exciting of order L={depth}; "
            f"collect at least {(m + 1) * depth - 1} samples or shorten T_ini + N",
            samples=T,
            columns=max(cols, 0),
            required=need,
        )


def _check_block(x: object, shape: tuple[int, int], name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != shape:
        raise DataError(f"{name} must have shape {shape}, got {arr.shape}", shape=arr.shape)
    if not np.isfinite(arr).all():
        raise DataError(f"{name} contains NaN/inf; the prediction is undefined")
    return arr
