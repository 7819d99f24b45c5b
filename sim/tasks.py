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


def segment_com(seg: Segment, tau: float) -> tuple[list[float], list[float]]:
    """``seg.com_at(tau)`` as plain floats (the same arithmetic, no small arrays).

    Returns:
        CoM relative to the stance sole [m] and its velocity [m/s], 3 floats each.
    """
    k_max = seg.com.shape[0] - 1
    s = min(max(tau, 0.0), 1.0) * k_max
    i = min(int(s), k_max - 1)
    a = s - i
    b = 1.0 - a
    (x0, y0, z0), (x1, y1, z1) = seg.com[i : i + 2].tolist()
    (u0, v0, w0), (u1, v1, w1) = seg.com_vel[i : i + 2].tolist()
    return ([b * x0 + a * x1, b * y0 + a * y1, b * z0 + a * z1],
            [b * u0 + a * u1, b * v0 + a * v1, b * w0 + a * w1])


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

    Computed in plain floats and written with one assignment per vector (this runs every
    1 kHz tick; 3-vector numpy operations cost more than the arithmetic).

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
    (cx, cy, cz), (vx, vy, vz) = segment_com(seg, tau)
    if com_xy is not None:
        cx, cy = float(com_xy[0]), float(com_xy[1])
        vx, vy = (0.0, 0.0) if com_xy_vel is None else (float(com_xy_vel[0]),
                                                        float(com_xy_vel[1]))
    s0, s1, s2 = swing_start.tolist()
    if seg.kind == DOUBLE:
        sw, swd = (s0, s1, s2), (0.0, 0.0, 0.0)
    else:
        beta, dbeta = blend_weight(tau)
        l0, l1 = seg.swing_offset.tolist()
        z, zd = swing_height(gait, tau)
        nb = 1.0 - beta
        sw = (nb * s0 + beta * l0, nb * s1 + beta * l1, nb * s2 + z)
        if tau >= 1.0:  # frozen: waiting for touchdown
            swd = (0.0, 0.0, 0.0)
        else:
            r = dbeta / seg.duration
            swd = (r * (l0 - s0), r * (l1 - s1), zd - r * s2)
    out.y[:] = (cx, cy, cz, 0.0, 0.0, 0.0, *sw, 0.0, 0.0, 0.0)
    out.yd[:] = (vx, vy, vz, 0.0, 0.0, 0.0, *swd, 0.0, 0.0, 0.0)
    return out


class OutputKinematics:
    """Stance-frame outputs and world-frame IK targets with work buffers allocated once.

    The 1 kHz controller's fast path for :func:`actual_outputs`, :func:`world_targets` and
    :func:`task_velocities` (same arithmetic, results in reused buffers: copy to keep).
    """

    def __init__(self) -> None:
        self.M_swing = pin.SE3.Identity()
        """Desired swing sole pose of the last :meth:`targets` (world) (reused)."""
        self.com = np.zeros(3)
        """(3,) desired CoM of the last :meth:`targets` (world) [m] (reused)."""
        self.R_pelvis = np.eye(3)
        """(3, 3) desired pelvis rotation of the last :meth:`targets` (reused)."""
        self._v3 = np.zeros(3)
        self._v3b = np.zeros(3)
        self._m33 = np.zeros((3, 3))
        self._bound: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._out: np.ndarray | None = None

    def _bind(self, y: np.ndarray, yd: np.ndarray, v_tasks: np.ndarray) -> None:
        """Slices of the caller's buffers, made once per set of buffers (the controller
        passes the same ones every tick)."""
        self._bound = (y, yd, v_tasks)
        self._y_parts = (y[0:3], y[3:6], y[6:9], y[9:12])
        self._yd_parts = (yd[0:3], yd[3:6], yd[6:9], yd[9:12])
        self._v_parts = tuple(v_tasks[i : i + 3] for i in range(0, 18, 3))

    def targets(self, anchor: pin.SE3, y: np.ndarray, yd: np.ndarray,
                v_tasks: np.ndarray) -> None:
        """:func:`world_targets` into :attr:`M_swing`, :attr:`com`, :attr:`R_pelvis`, then
        :func:`task_velocities` into ``v_tasks`` (18,).

        Args:
            anchor: The stance frame.
            y: (12,) desired outputs [m, rad].
            yd: (12,) their rates [m/s, rad/s].
            v_tasks: (18,) filled with the IK task velocities.
        """
        b = self._bound
        if b is None or b[0] is not y or b[1] is not yd or b[2] is not v_tasks:
            self._bind(y, yd, v_tasks)
        y_com, y_pel, y_sw, y_swr = self._y_parts
        R, p, v = anchor.rotation, anchor.translation, self._v3
        r = y.tolist()  # zero rotations (the usual case) skip the rpy matrices
        rolled = r[9] or r[10] or r[11]
        M_sw = self.M_swing
        M_sw.rotation = R @ pin.rpy.rpyToMatrix(y_swr) if rolled else R
        np.dot(R, y_sw, out=v)
        v += p
        M_sw.translation = v
        np.dot(R, y_com, out=self.com)
        self.com += p
        tilted = r[3] or r[4] or r[5]
        self.R_pelvis[:] = R @ pin.rpy.rpyToMatrix(y_pel) if tilted else R
        # Velocities: stance sole at rest; swing twist in its LOCAL frame; CoM in the world.
        yd_com, yd_pel, yd_sw, yd_swr = self._yd_parts
        v0, v1, v2, v3, v4, v5 = self._v_parts
        v0[:] = 0.0
        v1[:] = 0.0
        np.dot(R, yd_sw, out=v)
        # (M_sw.rotation is R when not rolled: same values, same memory layout.)
        np.dot(M_sw.rotation.T if rolled else R.T, v, out=v2)
        v3[:] = yd_swr
        np.dot(R, yd_com, out=v4)
        v5[:] = yd_pel

    def actual_outputs(self, out: np.ndarray, Rt: np.ndarray, p: np.ndarray, com: np.ndarray,
                       R_pelvis: np.ndarray, M_swing: pin.SE3) -> None:
        """:func:`actual_outputs` with the stance frame given as ``Rt`` (its rotation
        transposed) and ``p`` (its origin)."""
        if out is not self._out:  # slices made once per output buffer
            self._out, self._out_parts = out, (out[0:3], out[3:6], out[6:9], out[9:12])
        o_com, o_pel, o_sw, o_swr = self._out_parts
        v, m33 = self._v3, self._m33
        np.dot(Rt, np.subtract(com, p, out=v), out=o_com)
        o_pel[:] = pin.rpy.matrixToRpy(np.dot(Rt, R_pelvis, out=m33))
        np.dot(Rt, np.subtract(M_swing.translation, p, out=self._v3b), out=o_sw)
        o_swr[:] = pin.rpy.matrixToRpy(np.dot(Rt, M_swing.rotation, out=m33))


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
        self.planned_ticks = 0
        """Updates that had a planner target, since construction [-]."""
        self.clipped_ticks = 0
        """Of those, the updates that hit the bound [-]."""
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
        if target is not None:
            self.planned_ticks += 1
            self.clipped_ticks += self.clipped
        if self.clipped:
            np.clip(self.d, -self.limit, self.limit, out=self.d)
            self.d_dot[over & (self.d * self.d_dot > 0.0)] = 0.0

    @property
    def clipped_fraction(self) -> float | None:
        """Share of the planned updates held at the bound [-] (None before any plan)."""
        return self.clipped_ticks / self.planned_ticks if self.planned_ticks else None
