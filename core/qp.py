"""A thin, checked wrapper around one OSQP problem that is set up once and updated per step.

OSQP keeps its last iterate as the next starting point. After a failed solve that iterate is
garbage, so :meth:`OsqpQP.solve` always warm-starts explicitly from what the caller passes
(the shifted last *accepted* solution, or a reference guess): a failed solve never leaks into
the next one. OSQP also ignores, with only a printed message, an update whose bounds cross
(l > u); bounds are therefore checked here first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from core.errors import ConfigError, DataError, SolverError

__all__ = ["DaqpQP", "OsqpQP", "QpSize", "QpSolution", "dense_csc", "make_qp"]

_SOLVED = osqp.SolverStatus.OSQP_SOLVED


def dense_csc(M: np.ndarray, upper: bool = False) -> sp.csc_matrix:
    """CSC matrix with a full (or full upper-triangular) pattern, explicit zeros kept.

    OSQP's matrix updates need an unchanged sparsity pattern; storing every entry of a dense
    block keeps the pattern independent of exact zeros in the values.
    """
    M = np.asarray(M, dtype=float)
    rows, cols = M.shape
    if upper:
        counts = np.minimum(np.arange(1, cols + 1), rows)
        indptr = np.concatenate([[0], np.cumsum(counts)])
        indices = np.concatenate([np.arange(c) for c in counts]) if cols else np.zeros(0, int)
        data = M.T[np.triu(np.ones((rows, cols), dtype=bool)).T]
    else:
        indptr = np.arange(cols + 1) * rows
        indices = np.tile(np.arange(rows), cols)
        data = M.T.ravel()
    return sp.csc_matrix((data, indices, indptr), shape=(rows, cols))


@dataclass(frozen=True)
class QpSize:
    """Size of a QP as handed to the solver."""

    n_var: int
    """Decision variables [-]."""
    n_con: int
    """Constraint rows [-]."""
    nnz_p: int
    """Stored entries of the upper triangle of P [-]."""
    nnz_a: int
    """Stored entries of A [-]."""

    def __str__(self) -> str:
        return f"{self.n_var} var, {self.n_con} con, nnz P {self.nnz_p} A {self.nnz_a}"


@dataclass(frozen=True)
class QpSolution:
    """Outcome of one OSQP solve."""

    ok: bool
    """Whether OSQP reported "solved" (nothing else is accepted)."""
    status: str
    """OSQP status text ("solved", "primal infeasible", "maximum iterations reached"...)."""
    x: np.ndarray
    """Primal solution (meaningless unless ok) [-]."""
    y: np.ndarray
    """Dual solution (meaningless unless ok) [-]."""
    iterations: int
    """ADMM iterations [-]."""
    solve_time: float
    """Wall time of update + warm start + solve, measured here [s]."""
    pri_res: float
    """Primal residual [-]."""
    dua_res: float
    """Dual residual [-]."""


class OsqpQP:
    """min 0.5 x'Px + q'x s.t. l <= Ax <= u, set up once; q, l, u change per solve.

    Args:
        P: Upper-triangular CSC cost matrix.
        A: CSC constraint matrix.
        settings: OSQP settings (verbose and warm_starting are forced).
    """

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, **settings: object) -> None:
        self.n, self.m = P.shape[0], A.shape[0]
        if P.shape != (self.n, self.n) or A.shape[1] != self.n:
            raise ConfigError(f"QP shapes disagree: P {P.shape}, A {A.shape}")
        self.size = QpSize(self.n, self.m, int(P.nnz), int(A.nnz))
        self._solver = osqp.OSQP()
        opts = {"verbose": False, "warm_starting": True, "polishing": False, **settings}
        inf = np.full(self.m, np.inf)
        self._solver.setup(P, np.zeros(self.n), A, -inf, inf, **opts)

    def solve(
        self, q: np.ndarray, l: np.ndarray, u: np.ndarray, x0: np.ndarray, y0: np.ndarray
    ) -> QpSolution:
        """Updates q, l, u, warm-starts from (x0, y0) and solves.

        Raises:
            DataError: Non-finite q, NaN bounds or crossing bounds (l > u); nothing is solved.
        """
        _check_data(q, l, u)
        t0 = time.perf_counter()
        self._solver.update(q=q, l=l, u=u)
        self._solver.warm_start(x=x0, y=y0)
        res = self._solver.solve(raise_error=False)
        elapsed = time.perf_counter() - t0
        info = res.info
        ok = info.status_val == _SOLVED
        return QpSolution(
            ok=bool(ok),
            status=str(info.status),
            x=np.asarray(res.x, dtype=float),
            y=np.asarray(res.y, dtype=float),
            iterations=int(info.iter),
            solve_time=elapsed,
            pri_res=float(info.prim_res),
            dua_res=float(info.dual_res),
        )


_DAQP_STATUS = {
    1: "solved",
    2: "solved (soft constraints violated)",
    -1: "primal infeasible",
    -2: "cycling detected",
    -3: "unbounded",
    -4: "maximum iterations reached",
    -5: "nonconvex problem",
    -6: "overdetermined initial working set",
}


class DaqpQP:
    """The same problem and interface as :class:`OsqpQP`, solved by DAQP (dual active set).

    DAQP works on dense data: the first ``n_simple`` rows of A must be the identity on the
    first ``n_simple`` variables (they become DAQP's simple bounds); the other rows are dense.
    The working set is reset on every solve from the caller's dual warm start (nonzero
    multipliers mark active constraints), so a failed solve never seeds the next one.

    Raises:
        ConfigError: DAQP is not installed, or A does not start with the identity rows.
    """

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, n_simple: int, **settings: object):
        try:
            import daqp
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ConfigError(
                "solver='daqp' needs the daqp package: pip install 'exo-ddpc[fast]' "
                "(or use solver='osqp')"
            ) from exc
        self.n, self.m = P.shape[0], A.shape[0]
        head = A[:n_simple].toarray()
        expect = np.hstack([np.eye(n_simple), np.zeros((n_simple, self.n - n_simple))])
        if not np.array_equal(head, expect):
            raise ConfigError("DaqpQP needs the first n_simple rows of A to be [I 0]")
        self.size = QpSize(self.n, self.m, int(P.nnz), int(A.nnz))
        Pd = P.toarray()
        self._H = np.ascontiguousarray(np.triu(Pd) + np.triu(Pd, 1).T)
        self._A = np.ascontiguousarray(A[n_simple:].toarray())
        self._settings = {k: v for k, v in settings.items() if v is not None}
        self._model = daqp.Model()
        self._ready = False
        self._sense = np.zeros(self.m, dtype=np.intc)

    def solve(
        self, q: np.ndarray, l: np.ndarray, u: np.ndarray, x0: np.ndarray, y0: np.ndarray
    ) -> QpSolution:
        """Same contract as :meth:`OsqpQP.solve`."""
        _check_data(q, l, u)
        t0 = time.perf_counter()
        # Warm start: the accepted active set (DAQP flags: 1 active, 2 at the lower bound).
        self._sense[:] = 0
        self._sense[y0 > 0] = 1
        self._sense[y0 < 0] = 3
        if not self._ready:
            self._model.setup(self._H, q, self._A, u, l, self._sense)
            if self._settings:
                self._model.settings = {**self._model.settings, **self._settings}
            self._ready = True
        else:
            self._model.update(f=q, bupper=u, blower=l, sense=self._sense)
        x, _, flag, info = self._model.solve()
        elapsed = time.perf_counter() - t0
        ok = flag == 1
        x = np.asarray(x, dtype=float)
        lam = np.asarray(info["lam"], dtype=float)
        pri = float(np.maximum(np.maximum(l - self._Ax(x), self._Ax(x) - u), 0).max())
        return QpSolution(
            ok=ok,
            status=_DAQP_STATUS.get(int(flag), f"daqp exit flag {flag}"),
            x=x,
            y=lam,
            iterations=int(info["iterations"]),
            solve_time=elapsed,
            pri_res=pri,
            dua_res=0.0,
        )

    def _Ax(self, x: np.ndarray) -> np.ndarray:
        ns = self.m - self._A.shape[0]
        return np.concatenate([x[:ns], self._A @ x])


def make_qp(
    solver: str, P: sp.csc_matrix, A: sp.csc_matrix, n_simple: int, **settings: object
) -> OsqpQP | DaqpQP:
    """The QP backend by name: "osqp" (default) or "daqp" (dense dual active set)."""
    if solver == "osqp":
        return OsqpQP(P, A, **settings)
    if solver == "daqp":
        keep = {"max_iter": "iter_limit"}
        return DaqpQP(P, A, n_simple, **{keep[k]: v for k, v in settings.items() if k in keep})
    raise ConfigError(f"unknown QP solver {solver!r}; use 'osqp' or 'daqp'", field="solver")


def _check_data(q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
    if not np.isfinite(q).all():
        raise DataError("QP linear term contains NaN/inf (check references and past data)")
    if np.isnan(l).any() or np.isnan(u).any():
        raise DataError("QP bounds contain NaN (use +-inf for an absent bound)")
    bad = np.flatnonzero(l > u)
    if bad.size:
        raise DataError(
            f"QP lower bounds exceed upper bounds at rows {bad[:5].tolist()}: the "
            "constraint set is empty; check the CoP/CoM limits passed to the planner",
            rows=bad.tolist(),
        )


def require_solved(sol: QpSolution, what: str) -> None:
    """Raises SolverError naming the OSQP status unless the solve was accepted."""
    if not sol.ok:
        raise SolverError(
            f"{what}: OSQP status '{sol.status}' after {sol.iterations} iterations",
            status=sol.status,
            iterations=sol.iterations,
        )
