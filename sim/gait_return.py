"""The plan that takes a walk stopped before its first step back to a stand.

A stop or E-STOP that arrives during the initial double support (the weight shift onto the
first stance sole) used to freeze the CoM where it was: its velocity (up to about 0.1 m/s
sideways) was cancelled in one tick. On the realistic plant the IK then failed from the
measured posture (a fall at the first tick after an E-STOP 0.5 s into the shift); on the ideal
plant the torques saturated (LIMIT). Instead the ZMP reference goes smoothly back from where
the shift had taken it to where it began (under the standing CoM), with the final double
support's duration and shape, and the ZMP preview servo plans the CoM from its planned
position, velocity and acceleration now; the CoM height goes back to the standing height.
"""

from __future__ import annotations

import numpy as np

from core.errors import DataError
from sim.gait import DOUBLE, GaitConfig, Segment, WalkPlan, shift_weight
from sim.zmp_preview import PreviewConfig, plan_com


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
    n = round(cfg.final_double_support / dt)
    a, b = plan.zmp_ref[plan.index(t)], plan.zmp_ref[plan.index(seg.t0)]  # back to the start
    w = shift_weight(n)
    zref = a + w[:, None] * (b - a)
    com0 = _segment_state(seg, t, dt)
    pcfg = PreviewConfig(dt=dt, com_height=cfg.com_height, preview_time=cfg.preview_time)
    axes = [plan_com(zref[:, i], pcfg, com0[i]) for i in range(2)]
    com = np.stack([ax.pos for ax in axes], axis=1)
    vel = np.stack([ax.vel for ax in axes], axis=1)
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
    ret = Segment(DOUBLE, seg.stance, cfg.final_double_support, t, seg.stance_foot.copy(),
                  seg.swing_start.copy(), seg.swing_start.copy(), rel, v)  # fmt: skip
    times = t + dt * np.arange(n)
    zmp = np.stack([ax.zmp for ax in axes], axis=1)
    acc = np.stack([ax.acc for ax in axes], axis=1)
    return WalkPlan(cfg, (ret,), times, com, zmp, zref, vel, acc)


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
