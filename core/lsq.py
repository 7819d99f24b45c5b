"""Least-squares numerics of the data-driven model: the Hankel blocks, the Gram route and the
SVD route to G = Y_f Phi^+ (see :mod:`core.model` for the choice between them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, lapack

from core.errors import NotPersistentlyExciting
from core.hankel import numerical_rank

__all__ = [
    "HankelBlocks",
    "ModelDiagnostics",
    "diagnostics_from",
    "gram_upper",
    "solve_gram",
    "solve_svd",
    "split_hankel",
]


@dataclass(frozen=True)
class HankelBlocks:
    """The partitioned Hankel data of a fit, stacked in one buffer W = [U_p; Y_p; U_f; Y_f]."""

    W: np.ndarray
    """((m+p)*(T_ini+N), cols) all rows, regressor rows first [m]."""
    rows: int
    """Number of regressor rows of Phi = [U_p; Y_p; U_f], (m+p)*T_ini + m*N [-]."""

    @property
    def phi(self) -> np.ndarray:
        """Regressor Phi = [U_p; Y_p; U_f] (a view) [m]."""
        return self.W[: self.rows]

    @property
    def yf(self) -> np.ndarray:
        """Future outputs Y_f (a view) [m]."""
        return self.W[self.rows :]


def split_hankel(u: np.ndarray, y: np.ndarray, t_ini: int, horizon: int) -> HankelBlocks:
    """Builds [U_p; Y_p; U_f; Y_f] from validated signals (paper section II-B).

    Equal to slicing :func:`core.hankel.hankel_matrix` of u and y, written into one buffer
    without intermediate copies.
    """
    (T, m), p = u.shape, y.shape[1]
    depth = t_ini + horizon
    cols = T - depth + 1
    wu = np.lib.stride_tricks.sliding_window_view(u, (depth, m))[:, 0]  # (cols, L, m)
    wy = np.lib.stride_tricks.sliding_window_view(y, (depth, p))[:, 0]
    a, b = m * t_ini, (m + p) * t_ini
    rows = b + m * horizon
    W = np.empty((rows + p * horizon, cols))
    W[:a] = wu[:, :t_ini].reshape(cols, a).T
    W[a:b] = wy[:, :t_ini].reshape(cols, p * t_ini).T
    W[b:rows] = wu[:, t_ini:].reshape(cols, m * horizon).T
    W[rows:] = wy[:, t_ini:].reshape(cols, p * horizon).T
    return HankelBlocks(W=W, rows=rows)


@dataclass(frozen=True)
class ModelDiagnostics:
    """Rank and conditioning of the regressor Phi = [U_p; Y_p; U_f]."""

    rank: int
    """Numerical rank of Phi [-]."""
    rows: int
    """Rows of Phi, (m+p)*T_ini + m*N [-]."""
    cond: float
    """sigma_max / sigma_rank, conditioning of the retained part (inf if rank 0) [-]."""
    singular_values: np.ndarray
    """Singular values of Phi, descending [m]."""


def gram_upper(phi: np.ndarray) -> np.ndarray:
    """Phi Phi^T through one symmetric rank-k update; only the upper triangle is valid."""
    return blas.dsyrk(1.0, phi.T, trans=1)  # phi.T is F-contiguous: no copy


def solve_gram(
    gram: np.ndarray,
    cross_t: np.ndarray,
    lam: float,
    chol_rcond: float,
    lower_is_zero: bool = False,
) -> np.ndarray | None:
    """G = cross_t^T (gram + lam I)^-1 via Cholesky; None when too ill-conditioned.

    Args:
        gram: Phi Phi^T (upper triangle used) [m^2].
        cross_t: Phi Y_f^T, shape (rows, p*N) [m^2].
        lam: Absolute ridge lambda [m^2].
        chol_rcond: Smallest accepted reciprocal condition estimate [-].
        lower_is_zero: The strictly lower triangle of ``gram`` is zero (as from
            :func:`gram_upper`), which saves a copy when computing its norm.
    """
    M = np.array(gram, order="F")
    if lam > 0:
        M.flat[:: M.shape[0] + 1] += lam
    # 1-norm of the symmetric matrix from its upper triangle
    up = np.abs(M) if lower_is_zero else np.abs(np.triu(M))
    anorm = float((up.sum(axis=0) + up.sum(axis=1) - np.diag(up)).max())
    c, info = lapack.dpotrf(M, lower=0, clean=1, overwrite_a=1)
    if info != 0:
        return None
    rc, info = lapack.dpocon(c, anorm)
    if info != 0 or rc < chol_rcond:
        return None
    X, info = lapack.dpotrs(c, cross_t, lower=0)
    if info != 0:
        return None
    return np.ascontiguousarray(X.T)


def solve_svd(
    blocks: HankelBlocks, lam: float, rcond: float | None, m: int, t_ini: int, horizon: int
) -> tuple[np.ndarray, ModelDiagnostics]:
    """G via the truncated SVD pseudo-inverse (optionally ridge-damped)."""
    phi = blocks.phi
    U, s, Vt = np.linalg.svd(phi, full_matrices=False)
    diag = diagnostics_from(s, phi.shape, rcond)
    require_input_rank(phi, m, t_ini, horizon, rcond)
    r = diag.rank
    inv = s[:r] / (s[:r] ** 2 + lam)
    G = (blocks.yf @ Vt[:r].T) * inv @ U[:, :r].T
    return np.ascontiguousarray(G), diag


def require_input_rank(
    phi: np.ndarray, m: int, t_ini: int, horizon: int, rcond: float | None
) -> None:
    """Raises NotPersistentlyExciting when the input rows [U_p; U_f] are rank-deficient."""
    p_rows = phi.shape[0] - m * (t_ini + horizon)
    rows_u = np.vstack([phi[: m * t_ini], phi[m * t_ini + p_rows :]])
    s = np.linalg.svd(rows_u, compute_uv=False)
    rank = numerical_rank(s, rows_u.shape, rcond)
    if rank < rows_u.shape[0]:
        raise NotPersistentlyExciting(
            f"the input Hankel rows [U_p; U_f] have rank {rank} < {rows_u.shape[0]} = m*L: the "
            "input is not persistently exciting; collect more data, excite the gait more "
            "(vary step length/width and timing) or shorten T_ini + N",
            rank=rank,
            required=rows_u.shape[0],
        )


def diagnostics_from(
    s: np.ndarray, shape: tuple[int, int], rcond: float | None = None
) -> ModelDiagnostics:
    rank = numerical_rank(s, shape, rcond)
    cond = float(s[0] / s[rank - 1]) if rank > 0 else float("inf")
    return ModelDiagnostics(rank=rank, rows=shape[0], cond=cond, singular_values=s)
