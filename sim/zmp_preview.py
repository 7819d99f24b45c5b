"""Kajita ZMP preview control: a CoM trajectory whose cart-table ZMP tracks a reference.

Pure numerics (no I/O). The cart-table model at constant CoM height ``z_c`` has state
``x = (c, c_dot, c_ddot)`` per horizontal axis, jerk input ``u`` and output
``p = c - z_c / g * c_ddot`` (the ZMP). The optimal preview servo of Katayama/Kajita minimises
``sum Qe e^2 + R du^2`` with the ZMP error integrated; its gains are computed once per
(dt, z_c, Qe, R, preview) and applied to a whole reference with one correlation.

Reference: S. Kajita et al., "Biped walking pattern generation by using preview control of
zero-moment point", ICRA 2003.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.signal

from core.errors import ConfigError, DataError

GRAVITY = 9.81
"""Gravitational acceleration used by the cart-table model [m/s^2]."""


@dataclass(frozen=True)
class PreviewConfig:
    """Settings of the ZMP preview servo."""

    dt: float = 1e-3
    """Sample time of the plan [s]."""
    com_height: float = 0.85
    """Constant CoM height of the cart-table model [m]."""
    preview_time: float = 1.6
    """Length of the preview window [s]."""
    q_error: float = 1.0
    """Weight of the integrated ZMP error Qe [-]."""
    r_input: float = 1e-6
    """Weight of the jerk input R [-]."""

    def __post_init__(self) -> None:
        for name in ("dt", "com_height", "preview_time", "q_error", "r_input"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"PreviewConfig.{name} must be finite and > 0, got {value}")


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview servo ``u_k = -Gi sum(e) - Gx x_k - sum_j Gd[j] p_ref[k+j]``."""

    A: np.ndarray
    """(3, 3) cart-table state transition [-]."""
    B: np.ndarray
    """(3,) jerk input map [-]."""
    C: np.ndarray
    """(3,) ZMP output map [-]."""
    Gi: float
    """Gain on the integrated ZMP error [1/s^3]."""
    Gx: np.ndarray
    """(3,) state feedback gain [-]."""
    Gd: np.ndarray
    """(n_preview,) preview gains on the future reference, j = 1..n_preview [-]."""


@dataclass(frozen=True)
class CoMPlan:
    """A CoM trajectory on one horizontal axis and the ZMP it produces."""

    pos: np.ndarray
    """(K,) CoM position [m]."""
    vel: np.ndarray
    """(K,) CoM velocity [m/s]."""
    acc: np.ndarray
    """(K,) CoM acceleration [m/s^2]."""
    zmp: np.ndarray
    """(K,) ZMP of the cart-table model [m]."""


def preview_gains(cfg: PreviewConfig) -> PreviewGains:
    """Gains of the preview servo (cached per configuration)."""
    return _gains(cfg.dt, cfg.com_height, cfg.preview_time, cfg.q_error, cfg.r_input)


@lru_cache(maxsize=16)
def _gains(dt: float, zc: float, preview: float, qe: float, r: float) -> PreviewGains:
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    C = np.array([1.0, 0.0, -zc / GRAVITY])
    # Augmented (error-integral, state increment) system of Katayama.
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B])[:, None]
    Q = np.zeros((4, 4))
    Q[0, 0] = qe
    P = scipy.linalg.solve_discrete_are(At, Bt, Q, np.array([[r]]))
    S = float(r + (Bt.T @ P @ Bt)[0, 0])
    K = (Bt.T @ P @ At) / S
    Gi, Gx = float(K[0, 0]), K[0, 1:].copy()
    Ac = At - Bt @ K
    n_prev = round(preview / dt)
    Gd = np.empty(n_prev)
    Gd[0] = -Gi
    X = -Ac.T @ P @ np.array([1.0, 0.0, 0.0, 0.0])
    for j in range(1, n_prev):
        Gd[j] = float(Bt[:, 0] @ X) / S
        X = Ac.T @ X
    return PreviewGains(A=A, B=B, C=C, Gi=Gi, Gx=Gx, Gd=Gd)


def plan_com(zmp_ref: np.ndarray, cfg: PreviewConfig, x0: np.ndarray | None = None) -> CoMPlan:
    """CoM trajectory whose cart-table ZMP tracks ``zmp_ref`` on one axis.

    Args:
        zmp_ref: (K,) ZMP reference at the plan's sample times [m]; beyond the end it is
            held at its last value for the preview.
        cfg: Preview settings.
        x0: (3,) initial CoM position, velocity, acceleration; default at rest on
            ``zmp_ref[0]``.

    Returns:
        The CoM plan over the K samples.
    """
    p = np.asarray(zmp_ref, dtype=float).ravel()
    if p.size < 2 or not np.isfinite(p).all():
        raise DataError("ZMP reference must be a finite 1-D array of at least 2 samples")
    p, x, origin = _local(p, x0)
    g = preview_gains(cfg)
    n_prev = g.Gd.size
    padded = np.concatenate([p, np.full(n_prev + 1, p[-1])])
    # ff[k] = sum_{j=1..n_prev} Gd[j-1] p[k+j], a correlation (FFT: ~100x the window sum).
    ff = scipy.signal.fftconvolve(padded[1:], g.Gd[::-1], mode="valid")[: p.size]
    states = _simulate(cfg, np.concatenate([[0.0], x]), p, ff)
    pos, vel, acc = states[:, 1] + origin, states[:, 2], states[:, 3]
    return CoMPlan(pos=pos, vel=vel, acc=acc, zmp=states[:, 1:] @ g.C + origin)


def _local(p: np.ndarray, x0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, float]:
    """The reference and initial state relative to the reference's first sample.

    The servo's error integral starts at 0, which is its steady state only near the origin:
    its truncated preview gains do not sum to -Gx[0] (Gx[0] + sum(Gd) = 1.9e3 at 1.6 s), so at
    rest on a ZMP 7 m from the origin the plan moved the CoM 21 mm. A walk re-plans every few
    steps from where it is, and that transient grew with the distance walked (torques at
    their limit from about 11 s at 0.12 m steps, a fall after a few minutes). Planning about
    the first sample makes the plan the same wherever the walk is.

    Returns:
        (reference - origin, initial state with its position less origin, origin [m]).
    """
    origin = float(p[0])
    x = np.array([0.0, 0.0, 0.0]) if x0 is None else np.array(x0, dtype=float)
    if x0 is not None:
        x[0] -= origin
    return p - origin, x, origin


def _closed_loop(g: PreviewGains) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of the servo in closed loop, state z = (sum of past ZMP errors, x),
    inputs (p_ref[k], ff[k]):  u = -Gi (S + C x - p) - Gx x - ff."""
    A, B, C = g.A, g.B, g.C
    Phi = np.zeros((4, 4))
    Phi[0, 0] = 1.0
    Phi[0, 1:] = C
    Phi[1:, 0] = -B * g.Gi
    Phi[1:, 1:] = A - np.outer(B, g.Gi * C + g.Gx)
    Gamma = np.zeros((4, 2))
    Gamma[0, 0] = -1.0
    Gamma[1:, 0] = B * g.Gi
    Gamma[1:, 1] = -B
    return Phi, Gamma


_BLOCKS: dict[tuple[PreviewConfig, int], tuple[np.ndarray, ...]] = {}


def _block_matrices(cfg: PreviewConfig, block: int) -> tuple[np.ndarray, ...]:
    """(P, T, N, Phi^b) of :func:`_simulate`, cached per configuration and block size."""
    key = (cfg, block)
    g = preview_gains(cfg)
    if key not in _BLOCKS:
        Phi, Gamma = _closed_loop(g)
        pw = [np.eye(4)]
        for _ in range(block):
            pw.append(Phi @ pw[-1])
        P = np.vstack(pw[:block])  # (4b, 4): z_{s+i} = Phi^i z_s + ...
        H = np.stack([m @ Gamma for m in pw[:block]])  # Phi^j Gamma, j = 0..b-1
        T = np.zeros((block, 4, block, 2))
        for i in range(1, block):
            T[i, :, :i, :] = H[i - 1 :: -1].transpose(1, 0, 2)[:, :i, :]
        N = np.hstack([H[block - 1 - j] for j in range(block)])  # (4, 2b): to the next start
        _BLOCKS[key] = (P, T.reshape(4 * block, 2 * block), N, pw[block])
    return _BLOCKS[key]


def _simulate(
    cfg: PreviewConfig, z0: np.ndarray, p: np.ndarray, ff: np.ndarray, block: int = 100
) -> np.ndarray:
    """States z_k, k = 0..K-1, of the closed loop without a per-sample Python loop.

    The K samples are cut into blocks of ``block``; the inputs' effect inside every block is
    one matrix product for all blocks at once (a block-Toeplitz matrix of ``Phi^i Gamma``),
    and only the block start states are chained in a short loop (K / block steps).
    """
    P, T, N, Pb = _block_matrices(cfg, block)
    K = p.size
    nb = -(-K // block)
    w = np.zeros((nb * block, 2))
    w[:K, 0], w[:K, 1] = p, ff
    wb = w.reshape(nb, 2 * block)
    forced = wb @ T.T  # (nb, 4b)
    nxt = wb @ N.T  # (nb, 4)
    starts = np.empty((nb, 4))
    z = np.asarray(z0, dtype=float)
    for n in range(nb):
        starts[n] = z
        z = Pb @ z + nxt[n]
    states = (forced + starts @ P.T).reshape(nb * block, 4)
    return states[:K]


def plan_com_reference(
    zmp_ref: np.ndarray, cfg: PreviewConfig, x0: np.ndarray | None = None
) -> CoMPlan:
    """:func:`plan_com` by the plain per-sample loop (the reference the tests compare to)."""
    p, x, origin = _local(np.asarray(zmp_ref, dtype=float).ravel(), x0)
    g = preview_gains(cfg)
    n_prev = g.Gd.size
    padded = np.concatenate([p, np.full(n_prev + 1, p[-1])])
    windows = np.lib.stride_tricks.sliding_window_view(padded[1:], n_prev)[: p.size]
    ff = windows @ g.Gd
    out = np.empty((p.size, 3))
    zmp = np.empty(p.size)
    err_sum = 0.0
    A, B, C, Gx, Gi = g.A, g.B, g.C, g.Gx, g.Gi
    for k in range(p.size):
        out[k] = x
        zk = C @ x
        zmp[k] = zk
        err_sum += zk - p[k]
        u = -Gi * err_sum - Gx @ x - ff[k]
        x = A @ x + B * u
    return CoMPlan(pos=out[:, 0] + origin, vel=out[:, 1], acc=out[:, 2], zmp=zmp + origin)
