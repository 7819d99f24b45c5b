"""The fake backend's G fit: Hankel rank, conditioning and held-out error of toy data.

Same construction as the paper (Hankel matrices of depth L = T_ini + N, G = Y_f pinv([U_p;
Y_p; U_f])) in a few lines, so the fake backend reports real figures for its toy data.
"""

from __future__ import annotations

import numpy as np

from core.errors import DataError


def hankel(w: np.ndarray, depth: int) -> np.ndarray:
    """Block-Hankel matrix of ``w`` (T, m) with ``depth`` block rows: (depth*m, T-depth+1)."""
    T, _m = w.shape
    cols = T - depth + 1
    if cols < 1:
        raise DataError(f"{T} samples are too few for Hankel depth {depth}", samples=T)
    return np.concatenate([w[i : i + cols].T for i in range(depth)], axis=0)


def fit_report(u: np.ndarray, y: np.ndarray, T: int, T_ini: int, N: int) -> dict:
    """Fits G on the first ``T`` samples and scores it on the rest.

    Returns:
        ``rank``, ``rank_required``, ``cond`` and ``heldout_rmse`` [m] as a dict.
    """
    if len(u) < T + T_ini + N:
        raise DataError(
            f"{len(u)} samples are too few for T={T} plus a held-out window of {T_ini + N}; "
            "collect more walks or lower T",
            samples=len(u),
        )
    L = T_ini + N
    m, p = u.shape[1], y.shape[1]
    Hu, Hy = hankel(u[:T], L), hankel(y[:T], L)
    Up, Uf = Hu[: T_ini * m], Hu[T_ini * m :]
    Yp, Yf = Hy[: T_ini * p], Hy[T_ini * p :]
    A = np.vstack([Up, Yp, Uf])
    sv = np.linalg.svd(A, compute_uv=False)
    G = Yf @ np.linalg.pinv(A, rcond=1e-10)
    rank = int(np.linalg.matrix_rank(np.vstack([Hu, Hy])))
    Hu_t, Hy_t = hankel(u[T:], L), hankel(y[T:], L)
    pred = G @ np.vstack([Hu_t[: T_ini * m], Hy_t[: T_ini * p], Hu_t[T_ini * m :]])
    err = pred - Hy_t[T_ini * p :]
    return {
        "rank": rank,
        "rank_required": m * L,
        "cond": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        "heldout_rmse": float(np.sqrt(np.mean(err**2))),
    }
