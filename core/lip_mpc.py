"""LIP-MPC baseline (paper section V-A): the DDPC QP shape with linear inverted pendulum dynamics.

Per axis the LIP ``c'' = omega^2 (c - p)`` (omega^2 = g / z) with the CoP ``p`` held over each
interval dt discretises exactly to

    [c, v]_{k+1} = [[ch, sh/omega], [omega sh, ch]] [c, v]_k + [1 - ch, -omega sh] p_k,

ch = cosh(omega dt), sh = sinh(omega dt) (:func:`lip_matrices`).

Why not the (c, v) sparse form: over the 3 s horizon (N = 300 at 0.01 s) the unstable mode grows by
exp(omega T) ~ 4e4, so with free states the map from the CoPs to the late CoM is that badly
scaled; OSQP then gave spurious "primal infeasible" / iteration-limit verdicts on feasible
problems (issue 4; ``tests/test_lip_qp_nominal_states.py``): an uncapturable state (or a
slightly inconsistent reference) has a feasible optimum whose CoM diverges to ~1e9 m. The QP is
therefore written in the DCM coordinates xi = c + v/omega (unstable) and s = c - v/omega
(stable), each recursion run in its stable direction:

    s_{k+1} = b s_k + (1 - b) p_k            (b = exp(-omega dt), forwards from s_0)
    xi_k    = xi_{k+1} / a + (1 - 1/a) p_k   (a = exp(+omega dt), backwards)

with the capture-point terminal condition xi_N = p_{N-1} (the pendulum comes to rest over its
last CoP). Every xi_k is then a convex combination of p_k..p_{N-1}, and the measured initial
DCM must equal one: the stability constraint of intrinsically stable MPC, xi_0 = w' p with
w >= 0, sum 1 (:func:`dcm_condensed` gives these maps densely). Every block of the sparse
constraint matrix then has a bounded inverse. A slack d on the stability row, weighted by
``LIPConfig.w_dcm``, keeps the QP feasible when the state cannot be captured inside the CoP
boxes; it is reported as ``LipSolution.slack`` / ``PlanResult.slack_max`` (a plan with slack is
the best capture attempt of a falling pendulum).

Positions live in an *anchor frame*: world-aligned, origin at the stance sole centre when the
plan is made. Along the horizon the stance switches a few times; the caller gives the
stance-foot and other-foot positions of each point in that frame (:class:`AnchorFrame`), and
the plan is converted back to the eta/mu representation (CoM and CoP relative to both feet)
that the low-level controller tracks for DDPC too. Point k of the plan is the CoM after
interval k and the CoP held during it.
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
    "dcm_condensed",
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
    w_dcm: float = 1e5
    """Weight of the slack d on the stability (capturability) constraint xi_0 = w' p + d
    [1/m^2]. A quadratic penalty: d ~ 1e-4 m leaks even when capturable (an exact L1 penalty
    needed ~5x more OSQP iterations, 1e6 hit the iteration limit on uncapturable states, both
    measured on a condensed variant)."""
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
        if not (math.isfinite(self.w_dcm) and self.w_dcm > 0):
            raise ConfigError(f"w_dcm must be > 0, got {self.w_dcm}", field="w_dcm")

    @property
    def omega(self) -> float:
        """Pendulum natural frequency sqrt(g / z) [1/s]."""
        return math.sqrt(G / self.z_com)


def lip_matrices(z_com: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of one LIP axis: (A (2, 2), B (2,))."""
    w = math.sqrt(G / z_com)
    ch, sh = math.cosh(w * dt), math.sinh(w * dt)
    return np.array([[ch, sh / w], [w * sh, ch]]), np.array([1.0 - ch, -w * sh])


def dcm_condensed(config: LIPConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Condensed LIP prediction of one axis in DCM coordinates (capture-point terminal).

    Returns:
        (Xi (N + 1, N), S (N, N), bk (N,)): xi_k = Xi[k] p for k = 0..N (Xi[0] holds the
        stability weights), s_k = S[k - 1] p + bk[k - 1] s_0 for k = 1..N.
    """
    N, wdt = config.N, config.omega * config.dt
    ia, b = math.exp(-wdt), math.exp(-wdt)  # 1/a and b coincide: exp(-omega dt)
    Xi = np.zeros((N + 1, N))
    Xi[N, N - 1] = 1.0
    for k in range(N - 1, -1, -1):
        Xi[k] = ia * Xi[k + 1]
        Xi[k, k] += 1.0 - ia
    S = np.zeros((N, N))
    prev = np.zeros(N)
    for k in range(N):
        prev = b * prev
        prev[k] += 1.0 - b
        S[k] = prev
    return Xi, S, b ** np.arange(1, N + 1)


@dataclass(frozen=True)
class LipSolution:
    """The LIP QP's solution in the anchor frame."""

    ok: bool
    """Whether OSQP reported "solved"."""
    states: np.ndarray
    """(N, 4) X_1..X_N as (c_x, v_x, c_y, v_y) [m, m/s] (meaningless unless ok)."""
    cop: np.ndarray
    """(N, 2) CoP p_0..p_{N-1} [m]."""
    slack: np.ndarray
    """(2,) slack of the stability constraint, initial DCM minus the captured one [m]."""
    qp: QpSolution
    """Solver outcome (status, iterations, times, residuals)."""

    @property
    def com(self) -> np.ndarray:
        """(N, 2) CoM positions of X_1..X_N [m]."""
        return self.states[:, [0, 2]]


class LIPMPC:
    """Sparse LIP-MPC in DCM coordinates on OSQP, set up once; each step updates q and bounds.

    Variables: xi_1..xi_N (x then y), s_1..s_N (x then y), p_0..p_{N-1} (x then y), then the
    stability slacks d_x, d_y. Rows: the s recursion, the backward xi recursion with its
    terminal condition, the two stability rows xi_0 = xi_1 / a + (1 - 1/a) p_0 + d, the CoP
    boxes. Every block of the constraint matrix has a bounded inverse, unlike the (c, v) form.
    """

    source = "lip"

    def __init__(self, config: LIPConfig = LIPConfig()) -> None:
        self.config = cfg = config
        N = cfg.N
        self._cold = dcm_condensed(cfg)  # only for the first (cold) warm start
        ia = b = math.exp(-cfg.omega * cfg.dt)
        I2, IN = sp.identity(2), sp.identity(N)
        e0 = sp.csc_matrix(([1.0], ([0], [0])), shape=(1, N))
        eN = sp.csc_matrix(([1.0], ([N - 1], [N - 1])), shape=(N, N))
        s_rows = [None, sp.kron(I2, IN - b * sp.eye(N, k=-1)), -(1.0 - b) * sp.identity(2 * N),
                  None]
        xi_rows = [sp.kron(I2, IN - ia * sp.eye(N, k=1)), None,
                   sp.kron(I2, -(1.0 - ia) * sp.eye(N, k=1) - eN), None]
        stab = [sp.kron(I2, ia * e0), None, sp.kron(I2, (1.0 - ia) * e0), I2]
        box = [None, None, sp.identity(2 * N), None]
        A = sp.bmat([s_rows, xi_rows, stab, box], format="csc")
        D = sp.kron(sp.diags(cfg.q_com), IN) * 0.5  # c = (xi + s) / 2, cost q (c - r)^2
        P = sp.bmat([[D, D, None, None], [D, D, None, None],
                     [None, None, 2.0 * sp.kron(sp.diags(cfg.r_cop), IN), None],
                     [None, None, None, 2.0 * cfg.w_dcm * I2]], format="csc")
        self._qp = OsqpQP(
            sp.triu(P, format="csc"),
            A,
            eps_abs=cfg.eps_abs,
            eps_rel=cfg.eps_rel,
            max_iter=cfg.max_iter,
            check_termination=5,
        )
        self._q_com, self._r_cop, self._b = np.array(cfg.q_com), np.array(cfg.r_cop), b
        n = 6 * N + 2
        self._q, self._l, self._u = np.zeros(n), np.zeros(n), np.zeros(n)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def size(self) -> QpSize:
        """Size of the sparse DCM-form QP."""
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
            The solution (check ``ok``; ``slack`` says how far from capturable the state is).
        """
        N, w = self.config.N, self.config.omega
        x0 = _arr(x0, (4,), "x0")
        r_com, r_cop = _arr(r_com, (N, 2), "r_com"), _arr(r_cop, (N, 2), "r_cop")
        cop_lb = _arr(cop_lb, (N, 2), "cop_lb", allow_inf=True)
        cop_ub = _arr(cop_ub, (N, 2), "cop_ub", allow_inf=True)
        xi0, s0 = x0[:2] + x0[2:] / w, x0[:2] - x0[2:] / w
        q, l, u = self._q, self._l, self._u
        qr = (-(r_com * self._q_com).T).ravel()
        q[: 2 * N], q[2 * N : 4 * N] = qr, qr
        q[4 * N : 6 * N] = (-2.0 * (r_cop * self._r_cop).T).ravel()
        q[6 * N :] = 0.0
        l[: 4 * N] = 0.0
        l[0], l[N] = self._b * s0[0], self._b * s0[1]
        l[4 * N : 4 * N + 2] = xi0
        u[: 4 * N + 2] = l[: 4 * N + 2]
        l[4 * N + 2 :], u[4 * N + 2 :] = cop_lb.T.ravel(), cop_ub.T.ravel()
        xw, yw = self._warm(xi0, s0, r_cop, cop_lb, cop_ub, shift)
        sol = self._qp.solve(q, l, u, xw, yw)
        if sol.ok:
            self._last = (sol.x.copy(), sol.y.copy())
        xi, s = sol.x[: 2 * N].reshape(2, N), sol.x[2 * N : 4 * N].reshape(2, N)
        states = np.empty((N, 4))
        states[:, 0::2], states[:, 1::2] = (0.5 * (xi + s)).T, (0.5 * w * (xi - s)).T
        p = sol.x[4 * N : 6 * N].reshape(2, N).T.copy()
        return LipSolution(sol.ok, states, p, sol.x[6 * N :].copy(), sol)

    def _warm(
        self, xi0: np.ndarray, s0: np.ndarray, r_cop: np.ndarray, lb: np.ndarray,
        ub: np.ndarray, shift: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        N = self.config.N
        if self._last is None:
            Xi, S, bk = self._cold
            p = np.clip(r_cop, lb, ub).T
            xi, s = p @ Xi[1:].T, p @ S.T + s0[:, None] * bk
            x = np.concatenate([xi.ravel(), s.ravel(), p.ravel(), xi0 - p @ Xi[0]])
            return x, np.zeros(6 * N + 2)
        x, y = self._last
        k = min(max(int(shift), 0), N)

        def sh(v: np.ndarray) -> np.ndarray:
            g = v.reshape(-1, N)
            return np.concatenate([g[:, k:], np.repeat(g[:, -1:], k, axis=1)], axis=1).ravel()

        return (
            np.concatenate([sh(x[: 6 * N]), x[6 * N :]]),
            np.concatenate([sh(y[: 4 * N]), y[4 * N : 4 * N + 2], sh(y[4 * N + 2 :])]),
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
        cost = float(np.sum(dc**2 * self._q_com) + np.sum(dp**2 * self._r_cop))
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
            slack_max=float(np.abs(res.slack).max()),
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
