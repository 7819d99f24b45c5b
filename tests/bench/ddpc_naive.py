"""The naive DDPC step: eq. 6 uncondensed, OSQP set up from scratch on every call.

It keeps both mu_N and eta_N as variables with the data-driven model as equality rows, as a
generic DeePC/DDPC tool would. It exists as an independent cross-check of the condensed
planner (:class:`core.ddpc.DDPCPlanner`) in the tests, and as the baseline in the core
benchmark. Same constraints: CoP box, CoP coupling, soft CoM bounds on k >= 1.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from core.ddpc import plan_cost
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from core.qp import OsqpQP, dense_csc
from core.result import PlanResult

__all__ = ["solve_uncondensed"]


def solve_uncondensed(
    model: DataDrivenModel,
    hyper: Hyperparameters,
    u_ini: np.ndarray,
    y_ini: np.ndarray,
    r_eta: np.ndarray,
    r_mu: np.ndarray,
    mu_lb: np.ndarray,
    mu_ub: np.ndarray,
) -> PlanResult:
    """One DDPC step over (mu_N, eta_N, slack), built and set up from scratch.

    Args and result as :meth:`core.ddpc.DDPCPlanner.step` (default CoM bounds, no blocking).
    """
    t0 = time.perf_counter()
    N, m, p = hyper.N, model.m, model.p
    z = model.past_vector(u_ini, y_ini)
    lb, ub = np.asarray(hyper.com_lb), np.asarray(hyper.com_ub)
    steps = np.arange(1, N, hyper.com_bound_stride)
    comps = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
    idx = (steps[:, None] * p + comps[None, :]).ravel()
    nm, ne, ns = m * N, p * N, idx.size if hyper.com_soft else 0
    w = np.ones(N)
    w[N - 1] = hyper.terminal_weight  # the terminal cost, written out independently
    Qb = np.kron(np.diag(w), hyper.Q_matrix)
    Rb = np.kron(np.eye(N), hyper.R_matrix)
    P = sp.block_diag(
        [dense_csc(2 * Rb, upper=True), dense_csc(2 * Qb, upper=True)]
        + ([sp.identity(ns) * 2 * hyper.com_slack_weight] if ns else []),
        format="csc",
    )
    q = np.concatenate([-2 * Rb @ r_mu.ravel(), -2 * Qb @ r_eta.ravel(), np.zeros(ns)])
    zs = sp.csc_matrix((0, ns)) if ns else None

    def rows(mu_part, eta_part, slack_part=None):
        blocks = [mu_part, eta_part] + ([slack_part] if ns else [])
        return sp.hstack(blocks, format="csc")

    Aeq = rows(dense_csc(-model.G_u), sp.identity(ne), sp.csc_matrix((ne, ns)) if ns else zs)
    C = np.zeros((2 * N, nm))
    for k in range(N):
        for i in range(2):
            C[2 * k + i, 4 * k + 2 + i], C[2 * k + i, 4 * k + i] = 1.0, -1.0
    Acpl = rows(
        sp.csc_matrix(C), sp.csc_matrix((2 * N, ne)), sp.csc_matrix((2 * N, ns)) if ns else zs
    )
    Abox = rows(sp.identity(nm), sp.csc_matrix((nm, ne)), sp.csc_matrix((nm, ns)) if ns else zs)
    E = sp.identity(ne, format="csr")[idx]
    Aeta = rows(sp.csc_matrix((idx.size, nm)), E, sp.identity(ns) if ns else zs)
    parts = [Aeq, Abox, Aeta] + ([Acpl] if hyper.couple_cop else [])
    A = sp.vstack(parts, format="csc")
    free = model.G_past @ z
    d = (r_mu[:, 2:] - r_mu[:, :2]).ravel()
    elb = np.tile(lb[comps], steps.size)
    eub = np.tile(ub[comps], steps.size)
    l = np.concatenate([free, mu_lb.ravel(), elb] + ([d] if hyper.couple_cop else []))
    u = np.concatenate([free, mu_ub.ravel(), eub] + ([d] if hyper.couple_cop else []))
    settings = {"eps_abs": hyper.eps_abs, "eps_rel": hyper.eps_rel, "max_iter": hyper.max_iter}
    qp = OsqpQP(P, A, **settings)
    x0 = np.concatenate([r_mu.ravel(), r_eta.ravel(), np.zeros(ns)])
    sol = qp.solve(q, l, u, x0, np.zeros(A.shape[0]))
    elapsed = time.perf_counter() - t0
    if not sol.ok:
        return PlanResult.failure(
            sol.status, N, hyper.dt, "ddpc", sol.iterations, sol.solve_time, elapsed
        )
    mu = sol.x[:nm].reshape(N, m)
    eta = (free + model.G_u @ sol.x[:nm]).reshape(N, p)
    return PlanResult(
        status=sol.status,
        ok=True,
        mu=mu,
        eta=eta,
        cost=plan_cost(eta, mu, r_eta, r_mu, hyper.Q_matrix, hyper.R_matrix, w),
        iterations=sol.iterations,
        solve_time=sol.solve_time,
        step_time=elapsed,
        pri_res=sol.pri_res,
        dua_res=sol.dua_res,
        slack_max=float(np.abs(sol.x[nm + ne :]).max()) if ns else 0.0,
        dt=hyper.dt,
        source="ddpc",
    )
