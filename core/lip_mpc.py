"""LIP-MPC baseline (paper section V-A): the DDPC QP shape with linear inverted pendulum dynamics.

Per axis the LIP ``c'' = omega^2 (c - p)`` (omega^2 = g / z) with the CoP ``p`` held over each
interval dt discretises exactly to

    [c, v]_{k+1} = [[ch, sh/omega], [omega sh, ch]] [c, v]_k + [1 - ch, -omega sh] p_k,

ch = cosh(omega dt), sh = sinh(omega dt). The QP is sparse over states X_1..X_N and CoPs
p_0..p_{N-1} (the dynamics as equality rows), tracks a CoM and a CoP reference with the
stance-frame parts of Q and R, and keeps every CoP in the support polygon of its step.

Positions live in an *anchor frame*: world-aligned, origin at the stance sole centre when the
plan is made. Along the 3 s horizon (N = 300 at 0.01 s) the stance switches a few times; the
caller gives the stance-foot and other-foot positions of each point in that frame
(:class:`AnchorFrame`), and the plan is converted back to the eta/mu representation
(CoM and CoP relative to both feet) that the low-level controller tracks for DDPC too.
Point k of the plan is the CoM after interval k and the CoP held during it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from core.errors import ConfigError, DataError
from core.lip_frame import AnchorFrame, anchor_frame, lip_state_from
from core.qp import OsqpQP, QpSize, QpSolution
from core.result import PlanResult
from core.types import ETA_DIM, LEFT, MU_DIM

__all__ = [
    "LIPMPC",
    "AnchorFrame",
    "LIPConfig",
    "LipSolution",
    "anchor_frame",
    "lip_matrices",
    "lip_state_from",
]

G = 9.81


@dataclass(frozen=True)
class LIPConfig:
    """Settings of the LIP-MPC baseline (defaults from the paper, section V-A)."""

    z_com: float = 0.8
    """Pendulum height [m] (the paper uses 0.8 m rather than the 0.85 m CoM height)."""
    dt: float = 0.01
    """Discretisation step [s]."""
    N: int = 300
    """Horizon [samples] (3 s)."""
    q_com: tuple = (200.0, 200.0)
    """CoM tracking weight (x, y), as the stance part of the DDPC Q [1/m^2]."""
    r_cop: tuple = (1.0, 1.0)
    """CoP tracking weight (x, y), as the stance part of the DDPC R [1/m^2]."""
    eps_abs: float = 1e-5
    """OSQP absolute tolerance [m]."""
    eps_rel: float = 1e-5
    """OSQP relative tolerance [-]."""
    max_iter: int = 4000
    """OSQP iteration limit [-]."""

    def __post_init__(self) -> None:
        if not (self.z_com > 0 and self.dt > 0 and math.isfinite(self.z_com * self.dt)):
            raise ConfigError(f"z_com and dt must be > 0, got {self.z_com} m, {self.dt} s")
        if not (isinstance(self.N, int) and self.N >= 1):
            raise ConfigError(f"N must be a positive integer, got {self.N!r}", field="N")
        for name in ("q_com", "r_cop"):
            w = np.asarray(getattr(self, name), dtype=float)
            if w.shape != (2,) or not (np.isfinite(w).all() and (w > 0).all()):
                raise ConfigError(f"{name} must be two positive weights, got {w}", field=name)
            object.__setattr__(self, name, tuple(float(x) for x in w))

    @property
    def omega(self) -> float:
        """Pendulum natural frequency sqrt(g / z) [1/s]."""
        return math.sqrt(G / self.z_com)


def lip_matrices(z_com: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of one LIP axis: (A (2, 2), B (2,))."""
    w = math.sqrt(G / z_com)
    ch, sh = math.cosh(w * dt), math.sinh(w * dt)
    return np.array([[ch, sh / w], [w * sh, ch]]), np.array([1.0 - ch, -w * sh])


@dataclass(frozen=True)
class LipSolution:
    """The LIP QP's solution in the anchor frame."""

    ok: bool
    """Whether OSQP reported "solved"."""
    states: np.ndarray
    """(N, 4) X_1..X_N as (c_x, v_x, c_y, v_y) [m, m/s] (meaningless unless ok)."""
    cop: np.ndarray
    """(N, 2) CoP p_0..p_{N-1} [m]."""
    qp: QpSolution
    """Solver outcome (status, iterations, times, residuals)."""

    @property
    def com(self) -> np.ndarray:
        """(N, 2) CoM positions of X_1..X_N [m]."""
        return self.states[:, [0, 2]]


class LIPMPC:
    """Sparse LIP-MPC on OSQP, set up once; each step updates the initial state and bounds.

    Variables: X_1..X_N (4 each: c_x, v_x, c_y, v_y), then p_0..p_{N-1} (2 each).
    """

    source = "lip"

    def __init__(self, config: LIPConfig = LIPConfig()) -> None:
        self.config = cfg = config
        N = cfg.N
        A2, B2 = lip_matrices(cfg.z_com, cfg.dt)
        self.A = np.kron(np.eye(2), A2)  # state (c_x, v_x, c_y, v_y)
        self.B = np.zeros((4, 2))
        self.B[0:2, 0], self.B[2:4, 1] = B2, B2
        nx, nu = 4 * N, 2 * N
        self.nx, self.nu = nx, nu
        Cpos = np.zeros((2, 4))
        Cpos[0, 0] = Cpos[1, 2] = 1.0
        self._Cpos = Cpos
        Qc, Rc = np.diag(cfg.q_com), np.diag(cfg.r_cop)
        P = sp.block_diag(
            [sp.kron(sp.identity(N), 2.0 * Cpos.T @ Qc @ Cpos), sp.kron(sp.identity(N), 2.0 * Rc)],
            format="csc",
        )
        # Dynamics: X_{k+1} - A X_k - B p_k = 0 (X_0 enters the bounds of the first rows).
        Ax = sp.identity(nx) - sp.kron(sp.eye(N, k=-1), self.A)
        Au = -sp.kron(sp.identity(N), self.B)
        Aeq = sp.hstack([Ax, Au])
        Abox = sp.hstack([sp.csc_matrix((nu, nx)), sp.identity(nu)])
        A = sp.vstack([Aeq, Abox], format="csc")
        # Keep P's full upper pattern (block-diagonal 4x4 blocks have explicit structure).
        self._qp = OsqpQP(
            sp.triu(P, format="csc"),
            A,
            eps_abs=cfg.eps_abs,
            eps_rel=cfg.eps_rel,
            max_iter=cfg.max_iter,
            check_termination=5,
        )
        self._Qc, self._Rc = Qc, Rc
        self._q = np.zeros(nx + nu)
        self._l = np.zeros(nx + nu)
        self._u = np.zeros(nx + nu)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def size(self) -> QpSize:
        """Size of the sparse QP."""
        return self._qp.size

    def reset_warm_start(self) -> None:
        """Forgets the last accepted solution."""
        self._last = None

    def solve(
        self,
        x0: np.ndarray,
        r_com: np.ndarray,
        r_cop: np.ndarray,
        cop_lb: np.ndarray,
        cop_ub: np.ndarray,
        shift: int = 1,
    ) -> LipSolution:
        """Solves the LIP QP in the anchor frame.

        Args:
            x0: (4,) initial state [c_x, c_y, v_x, v_y] [m, m/s].
            r_com: (N, 2) CoM reference [m].
            r_cop: (N, 2) CoP reference [m].
            cop_lb: (N, 2) lower CoP bounds [m].
            cop_ub: (N, 2) upper CoP bounds [m].
            shift: Intervals elapsed since the last accepted solve (warm-start shift) [-].

        Returns:
            The solution (check ``ok``).
        """
        N = self.config.N
        x0 = _arr(x0, (4,), "x0")
        r_com, r_cop = _arr(r_com, (N, 2), "r_com"), _arr(r_cop, (N, 2), "r_cop")
        cop_lb = _arr(cop_lb, (N, 2), "cop_lb", allow_inf=True)
        cop_ub = _arr(cop_ub, (N, 2), "cop_ub", allow_inf=True)
        nx = self.nx
        X0 = np.array([x0[0], x0[2], x0[1], x0[3]])
        q, l, u = self._q, self._l, self._u
        q[:nx] = (-2.0 * (r_com @ self._Qc) @ self._Cpos).ravel()
        q[nx:] = (-2.0 * r_cop @ self._Rc).ravel()
        l[:nx] = 0.0
        l[:4] = self.A @ X0
        u[:nx] = l[:nx]
        l[nx:], u[nx:] = cop_lb.ravel(), cop_ub.ravel()
        xw, yw = self._warm(X0, r_cop, shift)
        sol = self._qp.solve(q, l, u, xw, yw)
        if sol.ok:
            self._last = (sol.x.copy(), sol.y.copy())
        return LipSolution(sol.ok, sol.x[:nx].reshape(N, 4), sol.x[nx:].reshape(N, 2), sol)

    def _warm(self, X0: np.ndarray, r_cop: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
        N, nx = self.config.N, self.nx
        if self._last is None:
            x = np.zeros(nx + self.nu)
            x[nx:] = r_cop.ravel()
            X = X0
            for k in range(N):  # roll the dynamics forward under the reference CoP
                X = self.A @ X + self.B @ r_cop[k]
                x[4 * k : 4 * k + 4] = X
            return x, np.zeros(nx + self.nu)
        x, y = self._last
        s = max(int(shift), 0)

        def sh(v: np.ndarray, w: int) -> np.ndarray:
            g = v.reshape(N, w)
            return np.concatenate([g[s:], np.repeat(g[-1:], min(s, N), axis=0)])[:N].ravel()

        return (
            np.concatenate([sh(x[:nx], 4), sh(x[nx:], 2)]),
            np.concatenate([sh(y[:nx], 4), sh(y[nx:], 2)]),
        )

    def plan(
        self,
        x0: np.ndarray,
        frame: AnchorFrame,
        r_eta: np.ndarray,
        r_mu: np.ndarray,
        half_extent: np.ndarray,
        shift: int = 1,
        stamp: float = 0.0,
    ) -> PlanResult:
        """One LIP-MPC step from DDPC-style references, returned as eta/mu plans.

        Args:
            x0: (4,) LIP state relative to the current stance sole (see lip_state_from).
            frame: Feet along the horizon in the anchor frame.
            r_eta: (N, 6) CoM reference relative to both feet [m] (z passes through).
            r_mu: (N, 4) CoP reference relative to both feet [m].
            half_extent: (2,) CoP half-extent around the stance sole centre [m].
            shift: Intervals elapsed since the last accepted solve [-].
            stamp: Device time of the state [s].

        Returns:
            PlanResult with source "lip"; failures carry the OSQP status.
        """
        t0 = time.perf_counter()
        N = self.config.N
        r_eta = _arr(r_eta, (N, ETA_DIM), "r_eta")
        r_mu = _arr(r_mu, (N, MU_DIM), "r_mu")
        st = np.asarray(frame.stance)
        ps = frame.stance_pos
        left = (st == LEFT)[:, None]
        r_com = ps + np.take_along_axis(r_eta, np.where(left, [0, 1], [3, 4]), axis=1)
        r_cop = ps + np.take_along_axis(r_mu, np.where(left, [0, 1], [2, 3]), axis=1)
        h = np.asarray(half_extent, dtype=float)
        res = self.solve(x0, r_com, r_cop, ps - h, ps + h, shift)
        sol = res.qp
        if not res.ok:
            return PlanResult.failure(
                sol.status,
                N,
                self.config.dt,
                self.source,
                sol.iterations,
                sol.solve_time,
                time.perf_counter() - t0,
                stamp,
            )
        com, p, status = res.com, res.cop, sol.status
        eta = np.empty((N, ETA_DIM))
        eta[:, 0:2], eta[:, 3:5] = com - frame.feet_l, com - frame.feet_r
        eta[:, 2], eta[:, 5] = r_eta[:, 2], r_eta[:, 5]
        mu = np.hstack([p - frame.feet_l, p - frame.feet_r])
        dc, dp = com - r_com, p - r_cop
        cost = float(np.sum(dc**2 * self._Qc.diagonal()) + np.sum(dp**2 * self._Rc.diagonal()))
        return PlanResult(
            status=status,
            ok=True,
            mu=mu,
            eta=eta,
            cost=cost,
            iterations=sol.iterations,
            solve_time=sol.solve_time,
            step_time=time.perf_counter() - t0,
            pri_res=sol.pri_res,
            dua_res=sol.dua_res,
            slack_max=0.0,
            dt=self.config.dt,
            source=self.source,
            stamp=stamp,
        )


def _arr(x: object, shape: tuple, name: str, allow_inf: bool = False) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != shape:
        raise DataError(f"{name} must have shape {shape}, got {a.shape}", shape=a.shape)
    if (np.isnan(a) if allow_inf else ~np.isfinite(a)).any():
        raise DataError(f"{name} contains non-finite values")
    return a
