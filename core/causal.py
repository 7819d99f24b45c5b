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
keeps its feedthrough), so G_u is block lower-triangular. Every sub-Gram matrix is a leading
block of ``Phi Phi^T``: the fit reuses the Gram and cross terms of the plain fit (N Cholesky
factorizations of at most (m+p) T_ini + m N rows).

Pure numerics: no files, no simulator.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from core.errors import DataError

__all__ = ["causal_from_gram", "causality_violation"]


def _symmetric(gram_upper: np.ndarray) -> np.ndarray:
    up = np.triu(gram_upper)
    return up + np.triu(up, 1).T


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
    gram = _symmetric(np.asarray(gram_upper, dtype=float))
    if lam > 0:
        gram.flat[:: rows + 1] += lam
    G = np.zeros((p * N, rows))
    for k in range(N):
        n = n_past + m * (k + int(feedthrough))
        try:
            c = sla.cho_factor(gram[:n, :n], lower=False, check_finite=False)
        except np.linalg.LinAlgError:
            raise DataError(
                f"causal fit: the data Gram matrix of block row {k} is not positive definite; "
                "use a ridge > 0 or collect more varied walks", row=k) from None
        G[p * k : p * (k + 1), :n] = sla.cho_solve(c, cross_t[:n, p * k : p * (k + 1)]).T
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
