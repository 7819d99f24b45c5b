"""The DDPC planner: the strictly convex QP of eq. 6, condensed, on OSQP.

The data-driven model makes the planned CoM affine in the planned CoP,
``eta_N = G_p z + G_u mu_N`` with ``z = [mu_ini; eta_ini]``, so eta_N is eliminated and the QP
runs over the CoP alone, written as the reference plus a deviation, ``mu_N = r_mu + E v``.
With ``couple_cop`` (default) both CoP coordinates describe one point: the deviation is the
same in both frames, so mu_R - mu_L keeps the foot offset p_L - p_R of the (consistent)
reference, and v holds 2 values per sample (or per block with move blocking)::

    min_v   sum_k w_k ||eta_k - r_eta_k||_Q^2 + ||mu_k - r_mu_k||_R^2 + w ||s||^2
    s.t.    box(mu_lb, mu_ub) on v                   (support polygon, both foot frames)
            eta_lb <= G_u (r_mu + E v) + G_p z + s <= eta_ub   (CoM bounds, soft, k >= 1)

Eliminating the coupling (instead of adding it as equality rows) halves the QP and keeps
ADMM fast. Without coupling, v is the four CoP coordinates per block. w_k is 1, except
``terminal_weight`` on the last sample (a terminal cost).

P and A depend only on G and the hyperparameters: OSQP is set up once per planner. A step
updates q (one matrix-vector product) and the bounds, warm-starts from the last *accepted*
solution shifted by the number of samples the past window advanced, and solves.

The first predicted output eta_0 has no feedthrough from mu (it is fixed by the past), so it
is never bounded; the other CoM bounds are softened by slack variables with a heavy
quadratic penalty, so a disturbed state gives a plan that returns inside, not an infeasible QP.

Move blocking (``move_block`` = b > 1) holds the CoP *deviation* for b samples, so the
planned CoP still jumps with the reference at a foot switch inside a block; each block keeps
the CoP inside the boxes of all its samples. It shrinks the QP by b and costs plan quality,
which the core benchmark measures against the unblocked plan.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from core.errors import ConfigError, DataError
from core.hyper import PAPER_DEFAULTS, Hyperparameters
from core.model import DataDrivenModel
from core.qp import QpSize, dense_csc, make_qp
from core.qp_terms import block_array, blocking_matrix, coupling_matrix, plan_cost, shift_rows
from core.result import PlanResult
from core.types import ETA_DIM, MU_DIM

__all__ = ["DDPCPlanner", "blocking_matrix", "coupling_matrix", "plan_cost"]


class DDPCPlanner:
    """Condensed DDPC QP for one data-driven model and one hyperparameter set.

    Args:
        model: Fitted model with T_ini and N matching ``hyper`` and m=4, p=6.
        hyper: Hyperparameters (weights, limits, solver settings, move blocking).

    Raises:
        ConfigError: Model and hyperparameters disagree.
    """

    source = "ddpc"

    def __init__(self, model: DataDrivenModel, hyper: Hyperparameters = PAPER_DEFAULTS) -> None:
        if (model.t_ini, model.horizon) != (hyper.t_ini, hyper.N):
            raise ConfigError(
                f"model has T_ini={model.t_ini}, N={model.horizon} but the hyperparameters "
                f"say T_ini={hyper.t_ini}, N={hyper.N}; refit G or change the set",
            )
        if (model.m, model.p) != (MU_DIM, ETA_DIM):
            raise ConfigError(f"DDPC needs m=4, p=6, got m={model.m}, p={model.p}")
        self.model, self.hyper = model, hyper
        self.N, self.m, self.p = hyper.N, MU_DIM, ETA_DIM
        self._build()
        self._last_x: np.ndarray | None = None
        self._last_y: np.ndarray | None = None

    # ----------------------------------------------------------------- setup (once)
    def _build(self) -> None:
        hp, N, m = self.hyper, self.N, self.m
        b = hp.move_block
        self.nb = -(-N // b)
        self.block_starts = np.arange(self.nb) * b
        self.w = 2 if hp.couple_cop else m  # variables per block
        self._E = coupling_matrix(N, b) if hp.couple_cop else blocking_matrix(N, m, b)
        self.nv = self.w * self.nb
        H, GuE = self._cost_terms()
        self._eta_rows()
        P, A = self._assemble(H, GuE)
        settings = {
            "eps_abs": hp.eps_abs,
            "eps_rel": hp.eps_rel,
            "max_iter": hp.max_iter,
            "scaling": hp.osqp_scaling,
            "check_termination": hp.check_termination,
        }
        if hp.time_limit > 0:
            settings["time_limit"] = hp.time_limit
        self._qp = make_qp(hp.solver, P, A, self.nv, **settings)
        self._q = np.zeros(self._qp.n)
        self._l = np.empty(self._qp.m)
        self._u = np.empty(self._qp.m)

    def _cost_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """Hessian H of v, G_u E, and the matrix K that builds q from [z; r_eta; e; r_mu]."""
        hp, N, E = self.hyper, self.N, self._E
        Gu, Gp = self.model.G_u, self.model.G_past
        GuE = Gu @ E
        Qb = np.kron(np.diag(hp.horizon_weights), hp.Q_matrix)
        Rb = np.kron(np.eye(N), hp.R_matrix)
        H = GuE.T @ Qb @ GuE + E.T @ Rb @ E
        F = 2.0 * GuE.T @ Qb
        # q_v = F (G_p z + G_u e - r_eta) + 2 E'Rb (e - r_mu)
        self._K = np.ascontiguousarray(
            np.hstack([F @ Gp, -F, F @ Gu + 2.0 * E.T @ Rb, -2.0 * E.T @ Rb])
        )
        self._Gp = np.ascontiguousarray(Gp)
        self._Gu = np.ascontiguousarray(Gu)
        self._zr = np.zeros(self._K.shape[1])
        self._e = np.zeros((N, self.m))
        self._Q, self._R, self._w = hp.Q_matrix, hp.R_matrix, hp.horizon_weights
        return H, GuE

    def _eta_rows(self) -> None:
        """CoM-bound rows: points k >= 1 on the stride, components with a finite bound."""
        hp = self.hyper
        lb, ub = np.asarray(hp.com_lb), np.asarray(hp.com_ub)
        self.eta_steps = np.arange(1, self.N, hp.com_bound_stride)
        self.eta_comps = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
        self.eta_idx = (self.eta_steps[:, None] * self.p + self.eta_comps[None, :]).ravel()
        self.ne = self.eta_idx.size
        self.ns = self.ne if hp.com_soft else 0  # slack variables
        n_steps = self.eta_steps.size
        self._eta_default = (
            np.tile(lb[self.eta_comps], n_steps),
            np.tile(ub[self.eta_comps], n_steps),
        )

    def _assemble(self, H: np.ndarray, GuE: np.ndarray) -> tuple[sp.csc_matrix, sp.csc_matrix]:
        """P and A of the condensed QP, dense blocks stored with their full pattern."""
        nv, ne = self.nv, self.ne
        Pv = dense_csc(2.0 * H, upper=True)
        eye_v = sp.identity(nv, format="csc")
        self._slack_scale = 1.0
        if not ne:
            return Pv, eye_v
        rows = dense_csc(GuE[self.eta_idx])
        if not self.hyper.com_soft:
            return Pv, sp.vstack([eye_v, rows], format="csc")
        # Slack in scaled units sigma = sqrt(w) s: cost sigma^2, column 1/sqrt(w). Keeps the
        # heavy penalty out of P's diagonal, which ADMM converges much better with.
        self._slack_scale = 1.0 / np.sqrt(self.hyper.com_slack_weight)
        P = sp.block_diag([Pv, sp.identity(ne, format="csc") * 2.0], format="csc")
        slack = sp.identity(ne, format="csc") * self._slack_scale
        A = sp.bmat([[eye_v, None], [rows, slack]], format="csc")
        return P, A

    @property
    def size(self) -> QpSize:
        """Size of the condensed QP handed to OSQP."""
        return self._qp.size

    def reset_warm_start(self) -> None:
        """Forgets the last accepted solution (the next step starts from the reference)."""
        self._last_x = self._last_y = None

    # ----------------------------------------------------------------- per step
    def step(
        self,
        u_ini: np.ndarray,
        y_ini: np.ndarray,
        r_eta: np.ndarray,
        r_mu: np.ndarray,
        mu_lb: np.ndarray,
        mu_ub: np.ndarray,
        eta_lb: np.ndarray | None = None,
        eta_ub: np.ndarray | None = None,
        shift: int = 1,
        stamp: float = 0.0,
        offset: np.ndarray | None = None,
    ) -> PlanResult:
        """Solves one DDPC step.

        Args:
            u_ini: (T_ini, 4) past CoP samples [m].
            y_ini: (T_ini, 6) past CoM samples [m].
            r_eta: (N, 6) CoM reference [m].
            r_mu: (N, 4) CoP reference [m]; its right-minus-left difference is the foot offset
                used by the CoP coupling.
            mu_lb: (N, 4) lower CoP bounds (support polygon in both frames) [m].
            mu_ub: (N, 4) upper CoP bounds [m].
            eta_lb: (N, 6) lower CoM bounds (default: the hyperparameters' com_lb) [m].
            eta_ub: (N, 6) upper CoM bounds (default: com_ub) [m].
            shift: Samples the past window advanced since the last accepted step [-].
            stamp: Device time of the state the plan is computed from [s].
            offset: (6,) output disturbance added to every predicted CoM sample,
                ``eta_k = (G_p z + G_u mu)_k + offset`` (an offset-free estimate, see
                :class:`core.offset_free.OutputDisturbance`); None: zero [m].

        Returns:
            The accepted plan, or a failure naming the OSQP status (never raises for one).

        Raises:
            DataError: Wrong shapes, non-finite data or crossing bounds.
        """
        t_start = time.perf_counter()
        N, m, p = self.N, self.m, self.p
        z = self.model.past_vector(u_ini, y_ini)
        r_eta = block_array(r_eta, (N, p), "r_eta")
        r_mu = block_array(r_mu, (N, m), "r_mu")
        mu_lb = block_array(mu_lb, (N, m), "mu_lb", allow_inf=True)
        mu_ub = block_array(mu_ub, (N, m), "mu_ub", allow_inf=True)
        if (mu_lb > mu_ub).any():
            raise DataError("mu_lb exceeds mu_ub somewhere: the CoP bounds are malformed")
        self._e[:] = r_mu  # the plan is the reference plus the (blocked) deviation v
        d = self._offset(offset)
        self._linear_term(z, r_eta if d is None else r_eta - d, r_mu)
        if not self._bounds(z, mu_lb, mu_ub, eta_lb, eta_ub, d):
            # the two frames' boxes do not overlap at the reference foot offset
            status = "primal infeasible (CoP boxes disjoint at the reference foot offset)"
            return self._failure(status, 0, 0.0, t_start, stamp)
        x0, y0 = self._warm_start(shift)
        sol = self._qp.solve(self._q, self._l, self._u, x0, y0)
        if not sol.ok:
            return self._failure(sol.status, sol.iterations, sol.solve_time, t_start, stamp)
        self._last_x, self._last_y = sol.x.copy(), sol.y.copy()
        mu = (self._E @ sol.x[: self.nv]).reshape(N, m) + self._e
        eta = (self._Gp @ z + self._Gu @ mu.ravel()).reshape(N, p)
        if d is not None:
            eta += d
        slack = np.abs(sol.x[self.nv :]).max() * self._slack_scale if self.ns else 0.0
        return PlanResult(
            status=sol.status,
            ok=True,
            mu=mu,
            eta=eta,
            cost=plan_cost(eta, mu, r_eta, r_mu, self._Q, self._R, self._w),
            iterations=sol.iterations,
            solve_time=sol.solve_time,
            step_time=time.perf_counter() - t_start,
            pri_res=sol.pri_res,
            dua_res=sol.dua_res,
            slack_max=float(slack),
            dt=self.hyper.dt,
            source=self.source,
            stamp=stamp,
        )

    def _offset(self, offset: np.ndarray | None) -> np.ndarray | None:
        """The checked (6,) output offset, or None for none."""
        if offset is None:
            return None
        d = np.asarray(offset, dtype=float)
        if d.shape != (self.p,) or not np.isfinite(d).all():
            raise DataError(f"offset must be {self.p} finite numbers, got shape {d.shape}")
        return d

    def _linear_term(self, z: np.ndarray, r_eta: np.ndarray, r_mu: np.ndarray) -> None:
        """q = K [z; r_eta; e; r_mu] into the preallocated buffer (slack part stays 0)."""
        zr, nz, ne, nm = self._zr, z.size, self.N * self.p, self.N * self.m
        zr[:nz], zr[nz : nz + ne] = z, r_eta.ravel()
        zr[nz + ne : nz + ne + nm], zr[nz + ne + nm :] = self._e.ravel(), r_mu.ravel()
        np.dot(self._K, zr, out=self._q[: self.nv])

    def _bounds(
        self,
        z: np.ndarray,
        mu_lb: np.ndarray,
        mu_ub: np.ndarray,
        eta_lb: np.ndarray | None,
        eta_ub: np.ndarray | None,
        offset: np.ndarray | None = None,
    ) -> bool:
        """Fills l and u; False when the CoP box of some block is empty."""
        nv = self.nv
        lo, hi = self._var_bounds(mu_lb, mu_ub, self._e)
        if (lo > hi).any():
            return False
        self._l[:nv], self._u[:nv] = lo, hi
        if self.ne:
            free = self._Gp @ z + self._Gu @ self._e.ravel()
            if offset is not None:
                free += np.tile(offset, self.N)
            free = free[self.eta_idx]
            self._l[nv:] = self._eta_bound(eta_lb, 0, "eta_lb") - free
            self._u[nv:] = self._eta_bound(eta_ub, 1, "eta_ub") - free
        return True

    def _failure(
        self, status: str, iterations: int, solve_time: float, t_start: float, stamp: float
    ) -> PlanResult:
        return PlanResult.failure(
            status,
            self.N,
            self.hyper.dt,
            self.source,
            iterations,
            solve_time,
            time.perf_counter() - t_start,
            stamp,
        )

    def _var_bounds(
        self, mu_lb: np.ndarray, mu_ub: np.ndarray, e: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Box on the deviation v: per sample, then intersected over each block.

        With coupling the deviation must keep the CoP in the boxes of both frames. A block whose
        samples' boxes do not intersect takes the box of its first sample; with CoP references
        at the stance sole centre this cannot happen (each box is the same around the
        reference), and the benchmark reports any CoP-polygon violation of blocked plans.
        """
        lo, hi = mu_lb - e, mu_ub - e  # bounds on the deviation from the reference
        if self.hyper.couple_cop:  # the deviation is the same in both frames
            lo = np.maximum(lo[:, :2], lo[:, 2:])
            hi = np.minimum(hi[:, :2], hi[:, 2:])
        k0 = self.block_starts
        if self.hyper.move_block == 1:
            return lo.ravel(), hi.ravel()
        blo = np.maximum.reduceat(lo, k0, axis=0)
        bhi = np.minimum.reduceat(hi, k0, axis=0)
        empty = (blo > bhi).any(axis=1)
        blo[empty], bhi[empty] = lo[k0[empty]], hi[k0[empty]]
        return blo.ravel(), bhi.ravel()

    def _eta_bound(self, given: np.ndarray | None, upper: int, name: str) -> np.ndarray:
        """Bounds on the bounded CoM rows: given (N, 6), or the hyperparameters' (upper=1)."""
        if given is None:
            return self._eta_default[upper]
        arr = block_array(given, (self.N, self.p), name, allow_inf=True)
        return arr.ravel()[self.eta_idx]

    def _warm_start(self, shift: int) -> tuple[np.ndarray, np.ndarray]:
        """Last accepted (x, y) shifted by whole blocks/strides, or zeros (the reference)."""
        nv, w = self.nv, self.w
        if self._last_x is None or self._last_y is None:
            x0 = np.zeros(self._qp.n)
            return x0, np.zeros(self._qp.m)  # zero deviation: the reference
        sb = round(shift / self.hyper.move_block)
        se = round(shift / self.hyper.com_bound_stride)
        x, y, nc = self._last_x, self._last_y, self.eta_comps.size
        x0 = shift_rows(x[:nv].reshape(self.nb, w), sb).ravel()
        y0 = shift_rows(y[:nv].reshape(self.nb, w), sb).ravel()
        if not self.ne:
            return x0, y0
        ys = shift_rows(y[nv:].reshape(-1, nc), se).ravel()
        if self.ns:
            x0 = np.concatenate([x0, shift_rows(x[nv:].reshape(-1, nc), se).ravel()])
        return x0, np.concatenate([y0, ys])
