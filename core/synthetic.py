"""Synthetic systems with known answers, for tests and benchmarks (seeded, pure numerics).

* :func:`random_lti` / :func:`simulate_lti`: random stable LTI systems (fundamental lemma).
* :func:`periodic_lip_gait`: the closed-form periodic LIP walk (CoM, velocity, footholds).
* :func:`lip_walk_data`: a CoP/CoM record in the eta/mu representation of a LIP walking with
  excitation, as the data-driven model is fitted on.
* :func:`closed_loop_benchmark`: a noisy *closed-loop* record of an unstable LTI plant (two
  LIP axes under DCM feedback plus an exogenous excitation), and :func:`open_loop_windows`,
  noise-free windows of the same plant under inputs chosen freely, as a planner chooses them:
  the benchmark of the predictor family (:mod:`core.predictors`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.bezier import bezier_fit
from core.lip_mpc import G, lip_matrices
from core.reference import GaitReference

__all__ = [
    "ClosedLoopRecord",
    "LTISystem",
    "PeriodicLipGait",
    "closed_loop_benchmark",
    "lip_walk_data",
    "open_loop_windows",
    "random_lti",
    "simulate_lti",
]


@dataclass(frozen=True)
class LTISystem:
    """x+ = A x + B u, y = C x (no feedthrough, as the CoP -> CoM map)."""

    A: np.ndarray
    """(n, n) state matrix, spectral radius < 1."""
    B: np.ndarray
    """(n, m) input matrix."""
    C: np.ndarray
    """(p, n) output matrix."""


def random_lti(n: int, m: int, p: int, seed: int, radius: float = 0.9) -> LTISystem:
    """A random stable LTI system with spectral radius ``radius``."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= radius / max(abs(np.linalg.eigvals(A)))
    return LTISystem(A=A, B=rng.standard_normal((n, m)), C=rng.standard_normal((p, n)))


def simulate_lti(sys: LTISystem, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Outputs y_k = C x_k for inputs u (T, m) from x0; returns (T, p)."""
    x = np.array(x0, dtype=float)
    y = np.empty((u.shape[0], sys.C.shape[0]))
    for k in range(u.shape[0]):
        y[k] = sys.C @ x
        x = sys.A @ x + sys.B @ u[k]
    return y


@dataclass(frozen=True)
class PeriodicLipGait:
    """Closed-form periodic LIP walk: CoP fixed at the stance sole centre, left stance first.

    The left foot of step 0 is at (0, +width/2); footholds advance by ``length`` per step and
    alternate sides. The CoM crosses the midline at each switch.
    """

    z: float = 0.8
    """Pendulum height [m]."""
    length: float = 0.15
    """Step length [m]."""
    width: float = 0.2
    """Lateral distance between the feet [m]."""
    duration: float = 1.0
    """Step duration [s]."""

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(com (M, 2), velocity (M, 2), stance foothold (M, 2)) at times t [s]."""
        t = np.asarray(t, dtype=float)
        w = math.sqrt(G / self.z)
        k = np.floor(t / self.duration).astype(int)
        s = t - k * self.duration - self.duration / 2
        sign = np.where(k % 2 == 0, 1.0, -1.0)
        foot = np.c_[self.length * k, sign * self.width / 2]
        a = (self.width / 2) / math.cosh(w * self.duration / 2)
        b = (self.length / 2) / math.sinh(w * self.duration / 2)
        com = np.c_[foot[:, 0] + b * np.sinh(w * s), foot[:, 1] - sign * a * np.cosh(w * s)]
        vel = np.c_[b * w * np.cosh(w * s), -sign * a * w * np.sinh(w * s)]
        return com, vel, foot

    def stance(self, t: np.ndarray) -> np.ndarray:
        """Stance foot (0 left, 1 right) at times t [s]."""
        return (np.floor(np.asarray(t) / self.duration).astype(int) % 2).astype(int)

    def reference(self, degree: int = 7, swing_height: float = 0.045) -> GaitReference:
        """The walk as a :class:`core.reference.GaitReference` (least-squares Bezier fit).

        The swing sole moves from the last foothold to the next with a minimum-jerk blend and
        a 16 h tau^2 (1 - tau)^2 lift; both are polynomials of degree <= 5, fitted exactly.
        """
        tau = np.linspace(0.0, 1.0, 201)
        com, _, foot = self.evaluate(np.minimum(tau, 1 - 1e-12) * self.duration)
        rel = np.c_[com - foot, np.full(tau.size, self.z)]
        blend = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sx = -self.length + 2 * self.length * blend
        swing = np.c_[
            sx, np.full(tau.size, -self.width), 16 * swing_height * tau**2 * (1 - tau) ** 2
        ]
        zeros = np.zeros((3, degree + 1))
        return GaitReference(
            step_length=self.length,
            step_width=self.width,
            duration=self.duration,
            com_height=self.z,
            alpha_com=bezier_fit(tau, rel, degree),
            alpha_swing=bezier_fit(tau, swing, degree),
            alpha_pelvis=zeros,
            alpha_swing_rot=zeros,
            name="periodic LIP walk (core.synthetic)",
        )


def lip_walk_data(
    T: int, dt: float, seed: int = 0, noise: float = 1e-4, z: float = 0.8, excite: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """(mu (T, 4), eta (T, 6)) of a LIP walking in place with excited CoP (both foot frames).

    A DCM feedback p = xi* + 2 (xi - xi*) steers the divergent component toward the stance
    foot; the CoP gets Gaussian excitation
    of ``excite`` [m]; the stance switches every 0.5 s between feet 0.2 m apart; ``noise`` [m]
    is added to both signals as measurement noise.
    """
    rng = np.random.default_rng(seed)
    A2, B2 = lip_matrices(z, dt)
    w = math.sqrt(G / z)
    feet = np.array([[0.0, 0.1], [0.0, -0.1]])  # left, right (world xy)
    x = np.array([[0.0, 0.0], [0.1, 0.0]])  # per axis [c, v] in the world
    steps_per_switch = max(round(0.5 / dt), 1)
    mu, eta = np.empty((T, 4)), np.empty((T, 6))
    for k in range(T):
        st = (k // steps_per_switch) % 2
        target = 0.6 * feet[st]  # the DCM is steered part-way toward the stance foot
        dcm = x[:, 0] + x[:, 1] / w
        p = target + 2.0 * (dcm - target) + excite * rng.standard_normal(2)
        c = x[:, 0]
        eta[k] = np.r_[c - feet[0], z, c - feet[1], z]
        mu[k] = np.r_[p - feet[0], p - feet[1]]
        for a in range(2):
            x[a] = A2 @ x[a] + B2 * p[a]
    return mu + noise * rng.standard_normal(mu.shape), eta + noise * rng.standard_normal(eta.shape)


@dataclass(frozen=True)
class ClosedLoopRecord:
    """A closed-loop record: plant, its inputs and outputs, and the exogenous excitation."""

    sys: LTISystem
    """The plant (two LIP axes: x = [c_x, v_x, c_y, v_y], u = CoP xy, y = CoM xy)."""
    u: np.ndarray
    """(T, 2) inputs (the CoP the feedback chose) [m]."""
    y: np.ndarray
    """(T, 2) measured outputs (CoM) [m]."""
    r: np.ndarray
    """(T, 2) exogenous excitation added to the feedback's CoP [m]."""


def lip_pair(dt: float = 0.02, z: float = 0.8) -> LTISystem:
    """Two decoupled LIP axes, CoP held over each dt (exact discretization)."""
    A2, B2 = lip_matrices(z, dt)
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    C = np.zeros((2, 4))
    for a in range(2):
        A[2 * a : 2 * a + 2, 2 * a : 2 * a + 2] = A2
        B[2 * a : 2 * a + 2, a] = B2
        C[a, 2 * a] = 1.0
    return LTISystem(A=A, B=B, C=C)


def closed_loop_benchmark(
    T: int = 2000,
    seed: int = 0,
    process_noise: float = 5e-4,
    meas_noise: float = 1e-4,
    excitation: float = 5e-3,
    dt: float = 0.02,
    z: float = 0.8,
) -> ClosedLoopRecord:
    """The unstable LIP pair under DCM feedback p = xi + 1.5 (xi - 0) + r, with noise.

    The feedback reads the true state; ``process_noise`` [m/s per sample] kicks the CoM
    velocity, ``meas_noise`` [m] is added to the recorded CoM, ``excitation`` [m] is the
    std of the white excitation r added to the CoP. Every future CoP in the record depends
    on earlier process noise through the feedback: least squares on it is biased.
    """
    rng = np.random.default_rng(seed)
    sys = lip_pair(dt, z)
    w = math.sqrt(G / z)
    x = np.zeros(4)
    u, y, r = np.empty((T, 2)), np.empty((T, 2)), np.empty((T, 2))
    for k in range(T):
        c, v = x[[0, 2]], x[[1, 3]]
        dcm = c + v / w
        r[k] = excitation * rng.standard_normal(2)
        u[k] = dcm + 1.5 * dcm + r[k]
        y[k] = c + meas_noise * rng.standard_normal(2)
        x = sys.A @ x + sys.B @ u[k]
        x[[1, 3]] += process_noise * rng.standard_normal(2)
    return ClosedLoopRecord(sys=sys, u=u, y=y, r=r)


def open_loop_windows(
    sys: LTISystem, t_ini: int, N: int, windows: int = 400, seed: int = 1,
    input_std: float = 5e-3, state_std: float = 0.02,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free windows of length T_ini + N with freely chosen (white) inputs.

    Returns:
        (phi (rows, windows), y_f (p N, windows)) stacked as the Hankel data of
        :mod:`core.predictors`: phi = [u_p; y_p; u_f], time-major.
    """
    rng = np.random.default_rng(seed)
    m, p, L = sys.B.shape[1], sys.C.shape[0], t_ini + N
    phi = np.empty(((m + p) * t_ini + m * N, windows))
    yf = np.empty((p * N, windows))
    for j in range(windows):
        u = input_std * rng.standard_normal((L, m))
        yy = simulate_lti(sys, u, state_std * rng.standard_normal(sys.A.shape[0]))
        phi[:, j] = np.r_[u[:t_ini].ravel(), yy[:t_ini].ravel(), u[t_ini:].ravel()]
        yf[:, j] = yy[t_ini:].ravel()
    return phi, yf
