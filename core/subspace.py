"""gamma-DDPC and SPC predictors from the Hankel data (see :mod:`core.predictors`).

gamma-DDPC (Breschi, Chiuso, Formentin, Automatica 2023): the LQ decomposition

    [Z_p; U_f; Y_f] = [[L11, 0, 0], [L21, L22, 0], [L31, L32, L33]] [Q1; Q2; Q3]

(Z_p = [U_p; Y_p]) parametrizes a trajectory by gamma: z = L11 g1, u_f = L21 g1 + L22 g2,
y_f = L31 g1 + L32 g2 + L33 g3. With g3 = 0 (the part of Y_f that neither the past nor the
future input explains: noise) the predictor is y_f = [L31 L32] [[L11, 0], [L21, L22]]^+
[z; u_f], which is the least-squares predictor Y_f Phi^+ computed without the normal
equations: the triangular factor has the conditioning of Phi, not its square.

SPC (Favoreel, De Moor, Van Overschee, "SPC: subspace predictive control", IFAC 1999): the
least-squares predictor y_f = L_w w_p + L_u u_f, with L_w w_p (the free response from the
past) reduced to its ``order`` leading singular directions, the system order: the other
directions only carry noise.

Pure numerics.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from core.errors import DataError
from core.hankel import numerical_rank

__all__ = ["gamma_ddpc", "spc"]


def _lq(data) -> np.ndarray:
    """Lower-triangular L of [Phi; Y_f] = L Q^T (economy: rows x rows) [m]."""
    W = np.vstack([data.phi, data.yf])
    if W.shape[1] < data.phi.shape[0]:
        raise DataError(f"{W.shape[1]} Hankel columns for {data.phi.shape[0]} regressor rows: "
                        "the LQ decomposition cannot determine gamma-DDPC; raise T")
    R = sla.qr(W.T, mode="r", check_finite=False)[0]
    return R[: W.shape[0]].T


def gamma_ddpc(data, rcond: float | None = None) -> np.ndarray:
    """G of gamma-DDPC with g3 = 0 (see the module docstring).

    The triangular system is solved exactly when its diagonal is well away from zero, else by
    the truncated pseudo-inverse (noise-free data: Y_p depends on the other rows).
    """
    L = _lq(data)
    b = data.phi.shape[0]
    Lzu, Ly = L[:b, :b], L[b:, :b]
    d = np.abs(np.diag(Lzu))
    tol = (rcond if rcond is not None else b * np.finfo(float).eps) * 1e3
    if d.min() > tol * d.max():
        # G Lzu = Ly  <=>  Lzu^T G^T = Ly^T (Lzu^T upper triangular)
        return np.ascontiguousarray(sla.solve_triangular(Lzu.T, Ly.T, lower=False,
                                                         check_finite=False).T)
    U, s, Vt = np.linalg.svd(Lzu)
    r = numerical_rank(s, Lzu.shape, rcond)
    return np.ascontiguousarray(((Ly @ Vt[:r].T) / s[:r]) @ U[:, :r].T)


def spc(G: np.ndarray, data, order: int | None = None, rcond: float | None = None) -> np.ndarray:
    """SPC: the least-squares ``G`` with its past part L_w projected on the ``order`` leading
    left singular vectors of L_w W_p (None: its numerical rank).

    Raises:
        DataError: ``order`` exceeds the rank available.
    """
    n_past = data.n_past
    Lw = G[:, :n_past]
    U, s, _ = np.linalg.svd(Lw @ data.phi[:n_past], full_matrices=False)
    rank = numerical_rank(s, (Lw.shape[0], data.phi.shape[1]), rcond)
    n = rank if order is None else order
    if n > s.size:
        raise DataError(f"SPC order {n} exceeds the {s.size} directions of the past response")
    Un = U[:, :n]
    out = np.array(G, dtype=float)
    out[:, :n_past] = Un @ (Un.T @ Lw)
    return out
