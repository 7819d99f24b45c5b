"""The plan that takes a walk stopped before its first step back to a stand.

A stop or E-STOP that arrives during the initial double support (the weight shift onto the
first stance sole) used to freeze the CoM where it was: its velocity (up to about 0.1 m/s
sideways) was cancelled in one tick. On the realistic plant the IK then failed from the
measured posture (a fall at the first tick after an E-STOP 0.5 s into the shift); on the ideal
plant the torques saturated (LIMIT). A ZMP preview plan from the state then went back to where
the shift began, but from a moving CoM the servo's plan reversed it within 20 ms, which the
device could not follow (the soles slid, repeated E-STOPs narrowed the stance until it fell).
Now the return is planned on the LIP's capture point (:func:`_dcm_return`): the weight goes
on to where the moving CoM can come to rest, stays a moment, and goes back to where the shift
began, with the final double support's duration and shape; the CoM height goes back to the
standing height.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from core.errors import DataError
from sim.gait import DOUBLE, GaitConfig, Segment, WalkPlan, shift_weight
from sim.zmp_preview import GRAVITY


def return_to_stand(cfg: GaitConfig, plan: WalkPlan, seg: Segment, t: float,
                    dt: float = 1e-3) -> WalkPlan:  # fmt: skip
    """One double-support segment from the plan's state at ``t`` back to the stand.

    Args:
        cfg: Gait settings (CoM height, preview, ZMP offset, final double support).
        plan: The walk being stopped.
        seg: Its current segment, a double support (the feet and the stance frame stay).
        t: Plan time now [s]; the returned plan starts here.
        dt: Sample time [s].

    Returns:
        A one-segment plan that ends at rest where the shift began (the ZMP reference's
        start, the standing CoM), at the segment's starting CoM height.

    Raises:
        DataError: ``seg`` is not a double support.
    """
    if seg.kind != DOUBLE:
        raise DataError(f"return_to_stand needs a double-support segment, got {seg.kind}")
    com0 = _segment_state(seg, t, dt)
    home = plan.zmp_ref[plan.index(seg.t0)]  # where the shift began: back there at the end
    com, vel, acc, zmp = _dcm_return(com0, home, cfg, dt)
    n = com.shape[0]
    idx = np.minimum(np.arange(n + 1), n - 1)
    rel = np.empty((n + 1, 3))
    rel[:, :2] = com[idx] - seg.stance_foot
    v = np.zeros((n + 1, 3))
    v[:, :2] = vel[idx]
    v[-1, :2] = 0.0
    # The height goes back to the standing height the segment began at (a quintic from the
    # planned height and vertical speed now, at rest at the end).
    K = seg.com.shape[0] - 1
    j = min(max(round((t - seg.t0) / seg.duration * K), 0), K)
    rel[:, 2], v[:, 2] = _quintic(seg.com[j, 2], seg.com_vel[j, 2], seg.com[0, 2], n * dt, n + 1)
    ret = Segment(DOUBLE, seg.stance, n * dt, t, seg.stance_foot.copy(),
                  seg.swing_start.copy(), seg.swing_start.copy(), rel, v)  # fmt: skip
    times = t + dt * np.arange(n)
    return WalkPlan(cfg, (ret,), times, com, zmp, zmp.copy(), vel, acc)


SHIFT_TIME = 0.15
"""Time the ZMP takes from where it is to where the CoM comes to rest [s]."""
HOLD_TIME = 0.4
"""Time the ZMP stays there before it goes home [s]."""
SETTLE_TIME = 0.3
"""Time the plan goes on with the ZMP at home, while the CoM settles there [s]."""


def _dcm_return(com0: np.ndarray, home: np.ndarray, cfg: GaitConfig,
                dt: float) -> tuple[np.ndarray, ...]:
    """(n, 2) CoM position, velocity, acceleration and ZMP of the return on the LIP.

    The ZMP goes from where it is now (``x - a / omega^2``) to a point ``p`` in
    :data:`SHIFT_TIME`, stays there :data:`HOLD_TIME`, then goes ``home`` with the final
    double support's duration and shape (and stays, :data:`SETTLE_TIME`). The capture
    point ``xi = x + v / omega`` is the ZMP's future,
    ``xi(t) = omega int_t^inf exp(-omega (s - t)) zmp(s) ds``, and ``p`` is the one point
    that makes it equal the CoM's capture point now: position, velocity,
    acceleration and ZMP are continuous at the stop, and the CoM (``x' = omega (xi - x)``)
    comes to rest at home.

    Why not the ZMP preview servo from the state now (as before): 0.4 s into the shift the
    CoM moves at up to 0.17 m/s sideways; from such a state the servo's plan reversed it
    within 20 ms (39 m/s^2 at 5 ms, a cart-table ZMP metres away), which the device cannot
    follow: on the realistic plant a sole unloaded at once and the feet slid 10-40 mm per
    E-STOP, so repeated E-STOPs during starts narrowed the stance until it fell. Stopping
    such a CoM needs its weight on the sole it moves to: ``p`` lies near that sole's centre.
    """
    omega = np.sqrt(GRAVITY / cfg.com_height)
    x0, v0, a0 = com0[:, 0], com0[:, 1], com0[:, 2]
    z0, xi0 = x0 - a0 / omega**2, x0 + v0 / omega
    n1, nh, n2 = (round(T / dt) for T in (SHIFT_TIME, HOLD_TIME, cfg.final_double_support))
    r1 = 0.5 - 0.5 * np.cos(np.pi * np.linspace(0.0, 1.0, n1))
    # zmp = base + p * shape (per axis), so xi(0), a weighted sum of the zmp, is affine in p.
    back = np.concatenate([shift_weight(n2), np.ones(round(SETTLE_TIME / dt))])
    shape = np.concatenate([r1, np.ones(nh), 1.0 - back])[:, None]
    base = np.concatenate([(1.0 - r1)[:, None] * z0, np.zeros((nh, 2)), back[:, None] * home])
    n, d = shape.shape[0], np.exp(-omega * dt)
    w = (1.0 - d) * d ** np.arange(n)  # zmp held over each sample
    p = (xi0 - w @ base - d**n * home) / (w @ shape)
    zmp = base + shape * p
    # xi_k = (1 - d) zmp_k + d xi_{k+1} backwards from xi_n = home; x forwards likewise.
    xi = scipy.signal.lfilter([1.0 - d], [1.0, -d], zmp[::-1], axis=0,
                              zi=(d * home)[None, :])[0][::-1]
    com = np.empty((n, 2))
    com[0] = x0
    com[1:] = scipy.signal.lfilter([1.0 - d], [1.0, -d], xi[:-1], axis=0,
                                   zi=(d * x0)[None, :])[0]
    vel = omega * (xi - com)
    acc = omega * (omega * (xi - zmp) - vel)
    return com, vel, acc, zmp


def _segment_state(seg: Segment, t: float, dt: float) -> np.ndarray:
    """(2, 3) the segment's own CoM xy position (plan world), velocity and acceleration at
    ``t``: the first segment's start blend (:func:`sim.gait._blend_start`) makes it differ
    from the preview plan's (by 1-1.6 cm 0.1-0.5 s into the shift)."""
    tau = (t - seg.t0) / seg.duration
    p, v = seg.com_at(tau)
    _, v_next = seg.com_at(tau + dt / seg.duration)
    return np.stack([p[:2] + seg.stance_foot, v[:2], (v_next[:2] - v[:2]) / dt], axis=1)


def _quintic(z0: float, v0: float, z1: float, T: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of the quintic from (z0, v0, 0) to (z1, 0, 0) over T, n samples."""
    s = np.linspace(0.0, 1.0, n)
    d, w = z1 - z0, v0 * T
    # z = z0 + w s + c3 s^3 + c4 s^4 + c5 s^5 with z(1) = z1, z'(1) = z''(1) = 0.
    c3, c4, c5 = 10 * d - 6 * w, -15 * d + 8 * w, 6 * d - 3 * w
    z = z0 + w * s + c3 * s**3 + c4 * s**4 + c5 * s**5
    dz = (w + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4) / T
    return z, dz
