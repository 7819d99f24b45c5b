"""Instrumental-variable predictor for closed-loop data (see :mod:`core.predictors`).

On closed-loop data the future inputs U_f depend on the noise through the feedback, so the
least-squares G = Y_f Phi^+ mixes the plant's response with the controller's. Instruments Z
correlated with the regressors but not with the noise give a consistent estimate: here the
past data itself (Z_p, which the future noise cannot influence) and the future part of an
exogenous signal that drives the inputs (the collection's excitation and the footholds it
walks to). Two-stage least squares: Phi is projected on the row space of
Z = [Z_p; W_f], Phi_hat = Phi V V^T (V: orthonormal basis of that row space), then

    G = Y_f Phi_hat^T (Phi_hat Phi_hat^T + lambda I)^-1 = (Y_f V)(Phi V)^T ((Phi V)(Phi V)^T
        + lambda I)^-1,

which for as many instruments as regressors is the basic IV estimate Y_f Z^T (Phi Z^T)^-1.

Pure numerics.
"""

from __future__ import annotations

import numpy as np

from core.errors import DataError
from core.hankel import numerical_rank
from core.lsq import gram_upper, solve_gram

__all__ = ["iv_fit"]


def iv_fit(data, ridge: float, rcond: float | None = None, chol_rcond: float = 1e-14
           ) -> np.ndarray:
    """G by two-stage least squares with instruments [Z_p; ``data.instruments``].

    Raises:
        DataError: No instruments, or fewer independent instruments than regressor rows
            (the excitation does not reach every future input).
    """
    if data.instruments is None:
        raise DataError("the iv predictor needs an instrument signal: collect walks with "
                        "excitation (`ddpc collect --com-excitation ...`) or pick another "
                        "predictor")
    rows = data.phi.shape[0]
    Z = np.vstack([data.phi[: data.n_past], data.instruments])
    _, s, Vt = np.linalg.svd(Z, full_matrices=False)
    r = numerical_rank(s, Z.shape, rcond)
    A = data.phi @ Vt[:r].T  # (rows, r): Phi in the instruments' coordinates
    rank_a = numerical_rank(np.linalg.svd(A, compute_uv=False), A.shape, rcond)
    if rank_a < min(rows, np.linalg.matrix_rank(data.phi)):
        raise DataError(
            f"the instruments reach only {rank_a} of the regressor's directions "
            f"({rows} rows): the excitation does not move every future input; excite more "
            "(larger or broader CoM-target excitation, varied steps) or use another predictor",
            rank=rank_a, rows=rows)
    B = data.yf @ Vt[:r].T
    gram = gram_upper(A)
    lam = ridge * float(np.trace(gram)) / rows
    G = solve_gram(gram, np.asfortranarray(A @ B.T), lam, chol_rcond, lower_is_zero=True)
    if G is not None:
        return G
    U, sa, Vat = np.linalg.svd(A, full_matrices=False)
    k = numerical_rank(sa, A.shape, rcond)
    inv = sa[:k] / (sa[:k] ** 2 + lam)
    return np.ascontiguousarray((B @ Vat[:k].T) * inv @ U[:, :k].T)
