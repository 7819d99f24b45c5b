"""The 12 task outputs of the paper (section IV-B) and the stance frame they live in.

``y = (p_com^st (3), phi_pelvis (3), p_sw (3), phi_sw (3))``: CoM relative to the stance sole,
pelvis roll/pitch/yaw, swing sole centre relative to the stance sole, swing sole roll/pitch/yaw,
all expressed in the *stance frame*: the stance sole's pose re-anchored at touchdown, flattened
(roll and pitch zeroed) with its yaw kept.

Desired swing position: ``p_sw^{xy}(tau) = (1 - beta(tau)) p_sw(q+) + beta(tau) lambda`` with a
minimum-jerk ``beta``; height from :func:`sim.gait.swing_height` (lands with a small downward
speed). Pelvis upright and swing sole flat, yaw aligned with the stance frame.
Pure numerics (Pinocchio SE3 types only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from sim.gait import DOUBLE, GaitConfig, Segment, blend_weight, swing_height

N_OUTPUTS = 12
TRACKED = np.array([3, 4, 6, 7, 8, 9, 10])
"""Indices of the outputs in the paper's tracking error: not the CoM, not the yaws."""


def flatten(M: pin.SE3) -> pin.SE3:
    """The pose with roll and pitch removed (yaw and position kept)."""
    R = M.rotation
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw), M.translation.copy())


def rpy_in(frame: pin.SE3, R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of rotation ``R`` (world) relative to ``frame`` [rad]."""
    return pin.rpy.matrixToRpy(frame.rotation.T @ R)


@dataclass
class TaskTargets:
    """Desired outputs and velocities for one tick (a reused buffer)."""

    y: np.ndarray
    """(12,) desired outputs in the stance frame [m, rad]."""
    yd: np.ndarray
    """(12,) their time derivatives [m/s, rad/s]."""

    @classmethod
    def empty(cls) -> TaskTargets:
        return cls(np.zeros(N_OUTPUTS), np.zeros(N_OUTPUTS))


def desired_outputs(
    out: TaskTargets,
    seg: Segment,
    tau: float,
    gait: GaitConfig,
    swing_start: np.ndarray,
    com_xy: np.ndarray | None = None,
    com_xy_vel: np.ndarray | None = None,
) -> TaskTargets:
    """Fills ``out`` with the desired outputs at phase ``tau`` of ``seg``.

    Args:
        out: Buffer to fill.
        seg: The current plan segment (its CoM is relative to its stance foothold).
        tau: Phase in the segment [-] (frozen at 1 while waiting for touchdown).
        gait: Swing height, landing speed, duration.
        swing_start: (3,) swing sole centre relative to the stance frame at the segment start
            (post-impact) [m].
        com_xy: (2,) planned CoM xy relative to the stance sole from a planner, overriding the
            segment's nominal CoM [m]; ``None`` uses the nominal.
        com_xy_vel: (2,) its velocity [m/s].
    """
    com, com_vel = seg.com_at(tau)
    out.y[0:3] = com
    out.yd[0:3] = com_vel
    if com_xy is not None:
        out.y[0:2] = com_xy
        out.yd[0:2] = 0.0 if com_xy_vel is None else com_xy_vel
    out.y[3:6] = 0.0
    out.yd[3:6] = 0.0
    out.y[9:12] = 0.0
    out.yd[9:12] = 0.0
    if seg.kind == DOUBLE:
        out.y[6:9] = swing_start
        out.yd[6:9] = 0.0
        return out
    beta, dbeta = blend_weight(tau)
    lam = seg.swing_offset
    frozen = tau >= 1.0
    out.y[6:8] = (1.0 - beta) * swing_start[:2] + beta * lam
    out.yd[6:8] = 0.0 if frozen else dbeta / seg.duration * (lam - swing_start[:2])
    z, zd = swing_height(gait, tau)
    out.y[8] = (1.0 - beta) * swing_start[2] + z
    out.yd[8] = 0.0 if frozen else zd - dbeta / seg.duration * swing_start[2]
    return out


def actual_outputs(
    out: np.ndarray, anchor: pin.SE3, com: np.ndarray, M_pelvis: pin.SE3, M_swing: pin.SE3
) -> np.ndarray:
    """Fills ``out`` (12,) with the measured outputs in the stance frame ``anchor``."""
    Rt = anchor.rotation.T
    out[0:3] = Rt @ (com - anchor.translation)
    out[3:6] = rpy_in(anchor, M_pelvis.rotation)
    out[6:9] = Rt @ (M_swing.translation - anchor.translation)
    out[9:12] = rpy_in(anchor, M_swing.rotation)
    return out


def world_targets(anchor: pin.SE3, y: np.ndarray) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
    """Swing sole pose, CoM position and pelvis rotation in the world from outputs ``y``."""
    R = anchor.rotation
    R_sw = R @ pin.rpy.rpyToMatrix(y[9:12]) if y[9:12].any() else R
    M_sw = pin.SE3(R_sw, anchor.translation + R @ y[6:9])
    com = anchor.translation + R @ y[0:3]
    R_pelvis = R @ pin.rpy.rpyToMatrix(y[3:6]) if y[3:6].any() else R
    return M_sw, com, R_pelvis


def task_velocities(out: np.ndarray, anchor: pin.SE3, M_swing: pin.SE3, yd: np.ndarray):
    """Fills ``out`` (18,) with the IK task velocities from the output rates ``yd``.

    Stance sole at rest; swing sole twist in its LOCAL frame (angular rates treated as small);
    CoM velocity in the world; pelvis angular velocity in the pelvis frame (upright, ~0).
    """
    R = anchor.rotation
    out[0:6] = 0.0
    out[6:9] = M_swing.rotation.T @ (R @ yd[6:9])
    out[9:12] = yd[9:12]
    out[12:15] = R @ yd[0:3]
    out[15:18] = yd[3:6]
    return out


class DeviationFilter:
    """Critically damped 2nd-order low-pass, with a bound, on a planner's CoM deviation.

    A planner's CoM xy reaches the IK only as its deviation ``d`` from the nominal CoM, through
    ``d_dd = w^2 (d_plan - d) - 2 w d_dot`` (``w = 1 / time_constant``), integrated at the
    control period, then clipped to ``|d| <= limit`` per axis (the velocity pointing further
    out is zeroed at the bound). A 100 Hz replan that moves the plan by millimetres therefore
    reaches the joints as a smooth, bounded change of the CoM target (a step of the target
    would put its differenced acceleration into the inverse-dynamics feedforward and saturate
    the ankles). Without a plan the deviation decays back to the nominal the same way.

    Args:
        time_constant: ``1 / w`` [s] (> 0).
        limit: Bound on each axis of the deviation [m] (> 0).
        dt: Integration step (the control period) [s].
    """

    def __init__(self, time_constant: float, limit: float, dt: float):
        self.w, self.limit, self.dt = 1.0 / time_constant, float(limit), float(dt)
        self.d = np.zeros(2)
        """(2,) filtered deviation [m]."""
        self.d_dot = np.zeros(2)
        """(2,) its rate [m/s]."""
        self.clipped = False
        """The last update hit the bound."""
        self._a = np.zeros(2)

    def reset(self) -> None:
        """Back to the nominal (zero deviation, at rest)."""
        self.d[:] = 0.0
        self.d_dot[:] = 0.0

    def update(self, target: np.ndarray | None) -> None:
        """One control period towards ``target`` (2,) [m]; ``None`` means zero deviation."""
        w, a = self.w, self._a
        if target is None:
            np.multiply(self.d, -w * w, out=a)
        else:
            np.subtract(target, self.d, out=a)
            a *= w * w
        a -= (2.0 * w) * self.d_dot
        self.d_dot += self.dt * a
        self.d += self.dt * self.d_dot
        over = np.abs(self.d) > self.limit
        self.clipped = bool(over.any())
        if self.clipped:
            np.clip(self.d, -self.limit, self.limit, out=self.d)
            self.d_dot[over & (self.d * self.d_dot > 0.0)] = 0.0
