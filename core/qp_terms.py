"""Building blocks of the DDPC QP: move-blocking maps, the eq. 6 cost, warm-start shifts."""

from __future__ import annotations

import numpy as np

from core.errors import DataError

__all__ = ["block_array", "blocking_matrix", "coupling_matrix", "plan_cost", "shift_rows"]


def blocking_matrix(N: int, m: int, block: int) -> np.ndarray:
    """(m*N, m*ceil(N/block)) zero-order-hold matrix: mu_k = v_{k // block}."""
    nb = -(-N // block)
    B = np.zeros((N * m, nb * m))
    for k in range(N):
        j = k // block
        B[k * m : (k + 1) * m, j * m : (j + 1) * m] = np.eye(m)
    return B


def coupling_matrix(N: int, block: int) -> np.ndarray:
    """(4N, 2*ceil(N/block)) map from held left-frame CoP c_j to mu_k = (c_j, c_j) (+ e_k)."""
    B2 = blocking_matrix(N, 2, block)
    E = np.zeros((4 * N, B2.shape[1]))
    for k in range(N):
        E[4 * k : 4 * k + 2] = B2[2 * k : 2 * k + 2]
        E[4 * k + 2 : 4 * k + 4] = B2[2 * k : 2 * k + 2]
    return E


def plan_cost(
    eta: np.ndarray,
    mu: np.ndarray,
    r_eta: np.ndarray,
    r_mu: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    weights: np.ndarray | None = None,
) -> float:
    """The eq. 6 objective sum_k w_k ||eta_k - r_eta_k||_Q^2 + ||mu_k - r_mu_k||_R^2
    (``weights`` w: (N,) multipliers of Q, default all 1)."""
    de, dm = eta - r_eta, mu - r_mu
    w = np.ones(len(de)) if weights is None else weights
    return float(np.einsum("k,ki,ij,kj->", w, de, Q, de)
                 + np.einsum("ki,ij,kj->", dm, R, dm))


def shift_rows(x: np.ndarray, s: int) -> np.ndarray:
    """Shifts a (groups, width) array by s groups, repeating the last group."""
    if s <= 0:
        return x
    if s >= x.shape[0]:
        return np.repeat(x[-1:], x.shape[0], axis=0)
    return np.concatenate([x[s:], np.repeat(x[-1:], s, axis=0)])


def block_array(
    x: object, shape: tuple[int, int], name: str, allow_inf: bool = False
) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != shape:
        raise DataError(f"{name} must have shape {shape}, got {arr.shape}", shape=arr.shape)
    bad = np.isnan(arr) if allow_inf else ~np.isfinite(arr)
    if bad.any():
        raise DataError(f"{name} contains {'NaN' if allow_inf else 'NaN/inf'} values")
    return arr
