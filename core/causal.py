"""Causal data-driven predictor: eta_k regressed on the past and mu_0..mu_k only.

The plain fit ``G = Y_f Phi^+`` lets every predicted output eta_k depend on the whole planned
input sequence mu_0..mu_{N-1}, future inputs included. On closed-loop data (the collection
walks: the low-level controller makes the CoP a function of the CoM state) the future CoP
carries information about the present state, and the least-squares fit uses it: a G fitted on
the nominal walks had one-step weights of up to 0.33 on mu_1 (the CoP *after* eta_0) and a
CoP-to-CoM gain of 0.4-0.5 of the pendulum's. A planner on such a G moves the CoP to change
the CoM in the past of that CoP, saturates on the sole edges and drifts in closed loop.

Here each block row k of G is its own ridge regression on the rows [mu_ini; eta_ini;
mu_0..mu_k] of Phi (the CoP sample mu_k, an average over the interval ending at eta_k's time,
keeps its feedthrough; ``feedthrough=False`` drops it), so G_u is block lower-triangular.
Every sub-Gram matrix is a leading block of ``Phi Phi^T``: the fit reuses the Gram and cross
terms of the plain fit and one Cholesky factorization.

Pure numerics: no files, no simulator.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from core.errors import DataError

__all__ = ["causal_fit", "causal_from_gram", "causality_violation", "closed_loop_fit"]


def _symmetric(gram_upper: np.ndarray) -> np.ndarray:
    up = np.triu(gram_upper)
    return up + np.triu(up, 1).T


def _row_sizes(m: int, p: int, t_ini: int, N: int, feedthrough: bool) -> list[int]:
    """Regressor rows of each block row k: the past and mu_0..mu_k (mu_{k-1} without
    feedthrough)."""
    n_past = (m + p) * t_ini
    return [n_past + m * (k + int(feedthrough)) for k in range(N)]


def causal_from_gram(
    gram_upper: np.ndarray,
    cross_t: np.ndarray,
    lam: float,
    m: int,
    p: int,
    t_ini: int,
    N: int,
    feedthrough: bool = False,
) -> np.ndarray:
    """Block lower-triangular G from the Gram and cross terms of the Hankel data.

    One Cholesky factorization serves every block row: the sub-Gram matrix of the first n
    rows is the leading block of ``Phi Phi^T + lambda I``, whose Cholesky factor is the
    leading block of the full factor.

    Args:
        gram_upper: Phi Phi^T (upper triangle used), Phi = [U_p; Y_p; U_f] [m^2].
        cross_t: Phi Y_f^T, shape (rows of Phi, p*N) [m^2].
        lam: Absolute ridge lambda added to each sub-Gram diagonal [m^2].
        m: Input dimension [-].
        p: Output dimension [-].
        t_ini: Past window T_ini [samples].
        N: Horizon [samples].
        feedthrough: Let eta_k depend on mu_k too (default: strictly causal, eta_k on
            mu_0..mu_{k-1}; see the module docstring) [-].

    Returns:
        (p*N, (m+p)*T_ini + m*N) G whose block row k is zero on mu_k..mu_{N-1} (on
        mu_{k+1}.. with ``feedthrough``).

    Raises:
        DataError: Shapes disagree, or a sub-Gram matrix is singular (no ridge and the data
            does not excite it); raise the ridge or collect more varied data.
    """
    n_past = (m + p) * t_ini
    rows = n_past + m * N
    if gram_upper.shape != (rows, rows) or cross_t.shape != (rows, p * N):
        raise DataError(
            f"causal fit: Gram {gram_upper.shape} / cross {cross_t.shape} do not match "
            f"m={m}, p={p}, T_ini={t_ini}, N={N} (need ({rows}, {rows}) and ({rows}, {p * N}))"
        )
    sizes = _row_sizes(m, p, t_ini, N, feedthrough)
    gram = _symmetric(np.asarray(gram_upper, dtype=float))
    if lam > 0:
        gram.flat[:: rows + 1] += lam
    n_max = max(sizes)
    R, info = lapack.dpotrf(gram[:n_max, :n_max], lower=0, clean=1)
    if info != 0:
        raise DataError(
            f"causal fit: the data Gram matrix is not positive definite (leading minor {info}); "
            "use a ridge > 0 or collect more varied walks", row=int(info))
    G = np.zeros((p * N, rows))
    for k, n in enumerate(sizes):
        Rn = R[:n, :n]
        b = np.ascontiguousarray(cross_t[:n, p * k : p * (k + 1)])
        x = sla.solve_triangular(Rn, sla.solve_triangular(Rn, b, trans="T", check_finite=False),
                                 check_finite=False)
        G[p * k : p * (k + 1), :n] = x.T
    return G


def causal_fit(
    phi: np.ndarray,
    yf: np.ndarray,
    gram_upper: np.ndarray,
    lam: float,
    m: int,
    p: int,
    t_ini: int,
    N: int,
    feedthrough: bool = True,
    rcond: float | None = None,
) -> np.ndarray:
    """:func:`causal_from_gram`, or the minimum-norm least squares of each block row when the
    Gram matrix is singular (noise-free, rank-deficient data without ridge)."""
    try:
        return causal_from_gram(gram_upper, np.asfortranarray(phi @ yf.T), lam, m, p, t_ini, N,
                                feedthrough)
    except DataError:
        if lam > 0 and np.isfinite(lam):
            raise
    G = np.zeros((p * N, phi.shape[0]))
    for k, n in enumerate(_row_sizes(m, p, t_ini, N, feedthrough)):
        x, *_ = np.linalg.lstsq(phi[:n].T, yf[p * k : p * (k + 1)].T, rcond=rcond)
        G[p * k : p * (k + 1), :n] = x.T
    return G


def causality_violation(
    G: np.ndarray, m: int, p: int, t_ini: int, N: int, feedthrough: bool = False
) -> float:
    """Largest weight of any eta_k on an input mu_j, j >= k (j > k with ``feedthrough``);
    0 for a causal G [-]."""
    n_past = (m + p) * t_ini
    worst = 0.0
    for k in range(N - int(feedthrough)):
        later = G[p * k : p * (k + 1), n_past + m * (k + int(feedthrough)) :]
        worst = max(worst, float(np.abs(later).max()))
    return worst


def closed_loop_fit(
    phi: np.ndarray,
    yf: np.ndarray,
    lam: float,
    m: int,
    p: int,
    t_ini: int,
    N: int,
) -> np.ndarray:
    """Causal G from one-step predictors of the measured outputs, chained over the horizon.

    Block row k regresses eta_k on the past, mu_0..mu_k and the *measured* eta_0..eta_{k-1}
    (interleaved regressor [Z_p; mu_0; eta_0; mu_1; ...]); its residual is the part of eta_k
    that nothing before it explains, which a feedback acting on earlier outputs cannot
    correlate with the regressors, so the fit is consistent on closed-loop data (Dinkla,
    Mulders, van Wingerden, Oomen, "Closed-loop aspects of data-enabled predictive control",
    IFAC 2023). The predicted outputs then replace the measured ones, k by k, which gives the
    linear map (past, mu_N) -> eta_N.
    """
    n_past = (m + p) * t_ini
    cols = phi.shape[1]
    X = np.empty((n_past + (m + p) * N, cols))
    X[:n_past] = phi[:n_past]
    for k in range(N):
        a = n_past + (m + p) * k
        X[a : a + m] = phi[n_past + m * k : n_past + m * (k + 1)]
        X[a + m : a + m + p] = yf[p * k : p * (k + 1)]
    n_max = n_past + (m + p) * (N - 1) + m
    theta = _one_step_solver(X[:n_max], yf, lam, p)
    G = np.zeros((p * N, n_past + m * N))
    for k in range(N):
        th = theta(k, n_past + (m + p) * k + m)  # (p, n) on [Z_p; mu_0; eta_0; ...; mu_k]
        row = th[:, :n_past].copy()
        g = np.zeros((p, m * N))
        for j in range(k + 1):
            a = n_past + (m + p) * j
            g[:, m * j : m * (j + 1)] += th[:, a : a + m]
            if j < k:  # eta_j -> its prediction, a linear map of the past and mu_0..mu_j
                Wj = th[:, a + m : a + m + p]
                row += Wj @ G[p * j : p * (j + 1), :n_past]
                g += Wj @ G[p * j : p * (j + 1), n_past:]
        G[p * k : p * (k + 1), :n_past] = row
        G[p * k : p * (k + 1), n_past:] = g
    return G


def _one_step_solver(X: np.ndarray, yf: np.ndarray, lam: float, p: int):
    """theta(k, n): the ridge regression of eta_k on the first n rows of X; one Cholesky
    factor serves all k; without ridge on singular data, the minimum-norm least squares."""
    n_max = X.shape[0]
    gram = X @ X.T
    if lam > 0:
        gram.flat[:: n_max + 1] += lam
    R, info = lapack.dpotrf(gram, lower=0, clean=1)
    if info != 0:
        if lam > 0 and np.isfinite(lam):
            raise DataError("closed-loop causal fit: the data Gram matrix is not positive "
                            "definite; raise the ridge or collect more varied walks",
                            row=int(info))

        def lstsq(k: int, n: int) -> np.ndarray:
            x, *_ = np.linalg.lstsq(X[:n].T, yf[p * k : p * (k + 1)].T, rcond=None)
            return x.T

        return lstsq
    cross = X @ yf.T

    def chol(k: int, n: int) -> np.ndarray:
        Rn = R[:n, :n]
        b = sla.solve_triangular(Rn, cross[:n, p * k : p * (k + 1)], trans="T",
                                 check_finite=False)
        return sla.solve_triangular(Rn, b, check_finite=False).T

    return chol
