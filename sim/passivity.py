"""Passivity-based joint tracking projected through the stance contact (paper IV-C).

On the 18 generalized coordinates of the floating-base model (Slotine-Li form)::

    qd_r  = qd_d - Lambda (q - q_d),   qdd_r = qdd_d - Lambda (qd - qd_d)
    F     = M qdd_r + C(q, qd) qd_r + g - K_D (qd - qd_r)

``K_D`` is diagonal: one value for the 6 base coordinates, one per joint of a leg in stance,
and one per joint of the swing leg. Why they differ: a joint damper acts on the
body through the leg's kinematics. A stance leg with its knee nearly straight (0.25 rad)
gears a vertical pelvis motion of 1 cm into about 0.19 rad of knee (and half of it at hip
and ankle), so K_D = 150 N m s/rad on its joints is a vertical damper of ~78 kN s/m on a
150 kg body (~500 1/s, twice that in double support): a loop a few milliseconds of
measurement delay destabilises (the 3.1 ms limit of ``ddpc eval limits``). A swing leg is
light instead: its dampers see the leg's own inertia (0.14-12 kg m^2), so they scale with
it; so do the ankle and hip-yaw dampers of a stance leg, which damp the foot on its
compliant contact and the leg's twist. Any uniformly positive definite damping keeps the
Slotine-Li law passive (Slotine and
Li, "Applied Nonlinear Control", 1991, section 9.2), so switching between such diagonals
at the stance changes keeps it so on each phase.

The base rows of ``F`` cannot be actuated: they are carried by the stance contact wrench
``f = J_cb^-T F_b`` and the joints get ``tau = F_j - J_cj^T f`` (LOCAL sole Jacobians split in
base and joint columns). In double support the base force is shared between the soles by the
CoM position along the line between them (the static LIP ratio). Joint-target and velocity
limits are applied to the targets, the torque clip last; a non-finite torque is rejected and
the last finite one held. Work buffers are allocated once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from core.errors import SolverError

LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class RobotDescription:
    """What the controller needs to know about the robot (from the nominal model)."""

    pin_model: pin.Model
    """Floating-base Pinocchio model (nq 19, nv 18)."""
    sole_frames: tuple[str, str]
    """Frame names of the LEFT and RIGHT sole centres."""
    q_lower: np.ndarray
    """(12,) joint position lower limits [rad]."""
    q_upper: np.ndarray
    """(12,) joint position upper limits [rad]."""
    qd_limit: np.ndarray
    """(12,) joint velocity limits [rad/s]."""
    tau_limit: np.ndarray
    """(12,) joint torque limits [N m]."""


class PassivityLaw:
    """The torque law with its own Pinocchio data (kinematics at the measured state).

    Args:
        robot: Model and limits.
        Lambda: Position-error rate [1/s].
        K_D: Damping on the joints of a stance leg [N m s/rad] (and on the base unless
            ``K_D_base``, and on the swing leg unless ``K_D_swing``).
        torque_limit: Clip applied last, on top of the model's limits [N m].
        K_D_base: Damping on the 6 base coordinates (one value or 6: linear xyz, angular
            xyz in the pelvis frame) [N s/m, N m s/rad]; None: ``K_D``.
        K_D_stance: (6,) damping on a stance leg's hip yaw, roll, pitch, knee, ankle pitch,
            roll [N m s/rad]; None: ``K_D``.
        K_D_swing: (6,) the same on the swing leg; None: ``K_D``.
        moment_length: Double support by :func:`distribute_wrench` with this length [m]
            (0: the static ratio, or the ZMP split).
        zmp_split: Double support split at the base wrench's ZMP (:meth:`_project_zmp`).
    """

    def __init__(self, robot: RobotDescription, Lambda: float, K_D: float, torque_limit: float,
                 K_D_base: float | None = None, K_D_stance=None, K_D_swing=None,
                 moment_length: float = 0.0, zmp_split: bool = False):
        self.robot, self.Lambda = robot, float(Lambda)
        self.moment_length = float(moment_length)
        self.zmp_split = bool(zmp_split)
        """Double support with ``moment_length`` 0: split at the base wrench's ZMP
        (:meth:`_project_zmp`) instead of the static ratio."""
        self._weight = float(pin.computeTotalMass(robot.pin_model)) * 9.81
        """Double support: 0 shares the base wrench by the static ratio; > 0 distributes it
        by :func:`distribute_wrench` with this length [m]."""
        self.K_D: float | np.ndarray = float(K_D)
        """The damping of the last :meth:`torques` call: a float, or (18,) per coordinate."""
        self._kd_phase: dict | None = None
        if K_D_base is not None or K_D_stance is not None or K_D_swing is not None:
            base = np.broadcast_to(np.asarray(K_D if K_D_base is None else K_D_base, float),
                                   (6,))
            stance = (np.full(6, float(K_D)) if K_D_stance is None
                      else np.asarray(K_D_stance, float))
            swing = np.full(6, float(K_D)) if K_D_swing is None else np.asarray(K_D_swing, float)
            # (stance foot, double support) -> the diagonal (LEFT = 0 is the first leg)
            self._kd_phase = {(0, False): np.r_[base, stance, swing],
                              (1, False): np.r_[base, swing, stance],
                              (0, True): np.r_[base, stance, stance],
                              (1, True): np.r_[base, stance, stance]}
        self.model = robot.pin_model
        self.data = self.model.createData()
        """Pinocchio data at the last measured q: frames, joint Jacobians and CoM."""
        self.sole_ids = tuple(self.model.getFrameId(n) for n in robot.sole_frames)
        # Live references into self.data (refreshed by every torques() call).
        self.sole_frames: tuple[pin.SE3, pin.SE3] = tuple(self.data.oMf[i] for i in self.sole_ids)
        """LEFT and RIGHT sole placements at the last measured q (world)."""
        self.pelvis: pin.SE3 = self.data.oMi[1]
        """Free-flyer (pelvis) placement at the last measured q (world)."""
        self.com: np.ndarray = self.data.com[0]
        """(3,) whole-body CoM at the last measured q (world) [m]."""
        self.tau = np.zeros(12)
        self.tau_last_good = np.zeros(12)
        self._tau_lim = np.minimum(robot.tau_limit, torque_limit)
        self._neg_tau_lim = -self._tau_lim
        self._neg_qd_lim = -np.asarray(robot.qd_limit, dtype=float)
        self.nonfinite = False
        """The last torque was non-finite and was replaced by the last finite one."""
        self.limited = False
        """The last torque hit the clip."""
        self._qd_r, self._qdd_r, self._F, self._w = (np.zeros(18) for _ in range(4))
        self._F_base, self._F_joints = self._F[:6], self._F[6:]
        self._targets: tuple = (None, None)
        self._abs = np.zeros(12)
        self._over = np.zeros(12, dtype=bool)
        self._dtau = np.zeros(12)

    def torques(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_d: np.ndarray,
        qd_d: np.ndarray,
        qdd_d: np.ndarray,
        stance: int,
        double_support: bool,
    ) -> np.ndarray:
        """Joint torques (12,) [N m] (a reused buffer).

        Args:
            q, v: Measured configuration (19,) and velocity (18,), Pinocchio convention.
            q_d, qd_d, qdd_d: Targets (19,), (18,), (18,); joint parts are clipped in place.
            stance: Stance foot (LEFT/RIGHT).
            double_support: Share the base force between both soles.

        Raises:
            SolverError: a contact Jacobian is singular.
        """
        model, data, rb = self.model, self.data, self.robot
        if q_d is not self._targets[0] or qd_d is not self._targets[1]:  # slices, made once
            self._targets = (q_d, qd_d, q_d[7:], qd_d[6:])
        q_dj, qd_dj = self._targets[2], self._targets[3]
        np.maximum(q_dj, rb.q_lower, out=q_dj)
        np.minimum(q_dj, rb.q_upper, out=q_dj)
        np.maximum(qd_dj, self._neg_qd_lim, out=qd_dj)
        np.minimum(qd_dj, rb.qd_limit, out=qd_dj)
        # qd_r = qd_d - Lambda e and qdd_r = qdd_d - Lambda (v - qd_d), in place (same
        # floating-point operations as the plain expressions).
        qd_r, qdd_r, F, w = self._qd_r, self._qdd_r, self._F, self._w
        np.multiply(pin.difference(model, q_d, q), -self.Lambda, out=qd_r)
        qd_r += qd_d
        np.subtract(v, qd_d, out=qdd_r)
        qdd_r *= -self.Lambda
        qdd_r += qdd_d
        np.dot(pin.crba(model, data, q), qdd_r, out=F)  # full symmetric M in pinocchio 3+
        # The Coriolis pass also leaves data.J = the joint Jacobians at q (what
        # computeJointJacobians would compute) and data.oMi at q.
        F += np.dot(pin.computeCoriolisMatrix(model, data, q, v), qd_r, out=w)
        F += pin.computeGeneralizedGravity(model, data, q)
        np.subtract(v, qd_r, out=w)
        if self._kd_phase is not None:
            self.K_D = self._kd_phase[(stance, bool(double_support))]
        w *= self.K_D
        F -= w
        pin.updateFramePlacements(model, data)
        pin.jacobianCenterOfMass(model, data, False)  # data.com[0] at the measured q
        tau = self._project(F, stance, double_support)
        np.abs(tau, out=self._abs)
        self.limited = np.count_nonzero(np.greater(self._abs, self._tau_lim, out=self._over)) > 0
        np.maximum(tau, self._neg_tau_lim, out=tau)
        np.minimum(tau, self._tau_lim, out=tau)
        # After the clip only NaN can be non-finite, and a NaN makes tau . tau NaN.
        self.nonfinite = not math.isfinite(float(np.dot(tau, tau)))
        if self.nonfinite:
            tau[:] = self.tau_last_good
        else:
            self.tau_last_good[:] = tau
        return tau

    def _project(self, F: np.ndarray, st: int, double_support: bool) -> np.ndarray:
        """``tau = F_j - sum_feet J_cj^T f`` with ``f = J_cb^-T (w F_b)`` (w: weight share)."""
        tau = self.tau
        np.copyto(tau, self._F_joints if F is self._F else F[6:])
        F_b = self._F_base if F is self._F else F[:6]
        if double_support and self.moment_length > 0.0:
            return self._project_distributed(tau, F_b, st)
        if not double_support:
            weights: tuple[tuple[int, float], ...] = ((st, 1.0),)
        elif self.zmp_split:
            return self._project_zmp(tau, F_b, st)
        else:
            w_o = self._other_foot_share(st)
            weights = ((st, 1.0 - w_o), (1 - st, w_o))
        for foot, w in weights:
            if w <= 0.0:
                continue
            J = pin.getFrameJacobian(self.model, self.data, self.sole_ids[foot], LOCAL)
            _, _, f, info = _dgesv(J[:, :6].T, F_b if w == 1.0 else w * F_b)
            if info != 0:
                raise SolverError("stance contact Jacobian is singular", info=info)
            tau -= J[:, 6:].T @ f
        return tau

    def _project_zmp(self, tau: np.ndarray, F_b: np.ndarray, st: int) -> np.ndarray:
        """Double support split at the base wrench's ZMP (:func:`split_at_zmp`)."""
        J = [pin.getFrameJacobian(self.model, self.data, i, LOCAL) for i in self.sole_ids]
        f = split_at_zmp(J[0][:, :6], J[1][:, :6], self.sole_frames, F_b, 1e-3 * self._weight)
        if f is None:
            raise SolverError("stance contact Jacobian is singular")
        for foot in (0, 1):
            tau -= J[foot][:, 6:].T @ f[foot]
        return tau

    def _project_distributed(self, tau: np.ndarray, F_b: np.ndarray, st: int) -> np.ndarray:
        """Double support with :func:`distribute_wrench`; a foot whose share would pull on
        the ground (negative normal force) carries nothing and the other one all."""
        J = [pin.getFrameJacobian(self.model, self.data, i, LOCAL) for i in self.sole_ids]
        w_o = self._other_foot_share(st)
        share = (1.0 - w_o, w_o) if st == 0 else (w_o, 1.0 - w_o)
        f = distribute_wrench(J[0][:, :6], J[1][:, :6], F_b, share, self.moment_length)
        if f is None:
            raise SolverError("double-support contact Jacobians are singular")
        for foot in (0, 1):
            tau -= J[foot][:, 6:].T @ f[foot]
        return tau

    def _other_foot_share(self, st: int) -> float:
        """Static LIP share of the weight on the non-stance foot in double support [-]."""
        data = self.data
        com = data.com[0]
        p_st = data.oMf[self.sole_ids[st]].translation[:2]
        d = data.oMf[self.sole_ids[1 - st]].translation[:2] - p_st
        share = float((com[:2] - p_st) @ d / max(float(d @ d), 1e-9))
        return min(max(share, 0.0), 1.0)


def distribute_wrench(Jb_l: np.ndarray, Jb_r: np.ndarray, F_b: np.ndarray,
                      share: tuple[float, float], moment_length: float):
    """Sole wrenches (force, moment; LOCAL sole frames) that carry the base wrench together.

    The weighted least-norm solution of ``Jb_l^T f_l + Jb_r^T f_r = F_b``: each sole's
    horizontal force costs ``1 / share`` (tangential loads follow the static weight share,
    so both soles use the same fraction of their friction cone), its normal force 1, its
    moments ``1 / (share moment_length^2)`` (a sole being unloaded is asked for little
    moment: it would tip). With a short ``moment_length`` the soles balance the
    body's moment with their normal forces (lever arms) instead of each sole's own moment:
    the static ratio (:meth:`PassivityLaw._project`) gives each sole its share of the whole
    base wrench, i.e. the CoP of each sole at the CoM's ground point, a rolling moment a
    sole cannot carry once the CoM is a few cm outside it (it rolls onto its edge). A sole
    whose solution pulls (negative normal force) gets nothing and the other one all.

    Args:
        Jb_l, Jb_r: (6, 6) base columns of the LEFT and RIGHT sole Jacobians (LOCAL).
        F_b: (6,) base wrench to carry.
        share: Static weight share of LEFT and RIGHT [-] (sum 1).
        moment_length: Length scale of the moments' cost [m] (> 0).

    Returns:
        (2, 6) LEFT and RIGHT sole wrenches, or None when the Jacobians are singular.
    """
    eps = 1e-3
    wi = np.empty(12)
    for foot in (0, 1):
        h = max(share[foot], 0.0) + eps
        wi[6 * foot: 6 * foot + 6] = (h, h, 1.0, *(3 * (h * moment_length * moment_length,)))
    A = np.hstack([Jb_l.T, Jb_r.T])  # (6, 12): F_b = A f
    B = A * wi  # A W^-1
    _, _, x, info = _dgesv(B @ A.T, F_b)
    if info != 0:
        return None
    f = (B.T @ x).reshape(2, 6)
    for foot in (0, 1):
        if f[foot, 2] < 0.0:  # pulls: the other sole carries everything
            other = (Jb_l, Jb_r)[1 - foot]
            _, _, g, info = _dgesv(other.T, F_b)
            if info != 0:
                return None
            f[foot] = 0.0
            f[1 - foot] = g
            break
    return f


def split_at_zmp(Jb_l: np.ndarray, Jb_r: np.ndarray, soles: tuple[pin.SE3, pin.SE3],
                 F_b: np.ndarray, min_fz: float) -> np.ndarray | None:  # fmt: skip
    """Sole wrenches (force, moment; LOCAL sole frames) that carry the base wrench, split at
    its ZMP (Kajita et al., "Biped walking stabilization based on linear inverted pendulum
    tracking", IROS 2010).

    The soles share the contact force by where the ZMP ``p`` lies on the segment between
    their centres (``s`` of the way from LEFT to RIGHT: LEFT carries ``1 - s``, RIGHT ``s``),
    and each sole's CoP sits on the line through ``p`` across the feet, at the sole's own
    centre laterally: the CoPs average to ``p``, so the body gets the same wrench. The static
    ratio instead gives each sole its share of the whole wrench, i.e. both CoPs at ``p``:
    between the feet during a weight shift, outside either sole (the stance ankle roll at
    its peak, the sole rolled onto its edge). A ZMP at or beyond a sole centre (``s`` outside
    (0, 1)) puts everything on that sole.

    Args:
        Jb_l, Jb_r: (6, 6) base columns of the LEFT and RIGHT sole Jacobians (LOCAL).
        soles: LEFT and RIGHT sole placements (world).
        F_b: (6,) base wrench to carry.
        min_fz: Vertical contact force [N] below which the ZMP is not defined: split by the
            soles' centres' midpoint instead (half each, CoPs at the ZMP).

    Returns:
        (2, 6) LEFT and RIGHT sole wrenches, or None when a Jacobian is singular.
    """
    f = np.empty((2, 6))
    for foot, Jb in enumerate((Jb_l, Jb_r)):
        _, _, x, info = _dgesv(Jb.T, F_b)  # this sole alone carries F_b
        if info != 0:
            return None
        f[foot] = x
    R0, c0, c1 = soles[0].rotation, soles[0].translation, soles[1].translation
    F = R0 @ f[0, :3]  # the contact force (world)
    M = np.cross(c0, F) + R0 @ f[0, 3:]  # its moment about the origin (world)
    h = 0.5 * (c0[2] + c1[2])  # the ground plane of the ZMP
    d = c1[:2] - c0[:2]
    if F[2] < min_fz:
        f *= 0.5
        return f
    p = np.array([(h * F[0] - M[1]) / F[2], (M[0] + h * F[1]) / F[2], h])
    s = float((p[:2] - c0[:2]) @ d / max(float(d @ d), 1e-12))
    if not 0.0 < s < 1.0:
        a = min(max(s, 0.0), 1.0)
        f[0] *= 1.0 - a
        f[1] *= a
        return f
    u = np.array([-d[1], d[0]]) / math.sqrt(float(d @ d))  # across the feet: along them
    for foot, a in ((0, 1.0 - s), (1, s)):
        c = soles[foot].translation
        cop = np.array([*(c[:2] + float((p[:2] - c[:2]) @ u) * u), h])
        f[foot] *= a
        f[foot, 3:] += soles[foot].rotation.T @ np.cross(cop - p, a * F)
    return f
