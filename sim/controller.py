"""The 1 kHz low-level controller (paper section IV-C): outputs -> IK -> passivity-based torques.

Per tick:

1. Stance logic: in single support the phase tau = (t - t0)/t_d runs and freezes at 1 until
   the swing sole's normal force passes ``switch_force`` (of body weight) with tau past
   ``switch_min_phase``; then the stance switches instantly and the new stance frame is
   re-anchored at the landed sole (flattened, yaw kept). Double-support segments end on time.
2. Task outputs (:mod:`sim.tasks`) from the walk plan segment. A planner's
   :class:`core.types.PlanSegment` (picked at the controller's own clock) gives the CoM xy
   target (paper IV-C, :mod:`sim.plan_coupling`): its linearly interpolated positions and
   velocities, the step between consecutive plans blended out over ``plan_blend``; the
   deviation from the nominal CoM is clipped to ``plan_deviation_limit`` as a safety bound
   only. (``plan_filter`` > 0 restores the former coupling: the deviation low-passed by
   :class:`sim.tasks.DeviationFilter`.)
3. Newton-Raphson IK (:mod:`sim.ik`) to ``q_d``; ``qd_d = J^-1 y_dot``; ``qdd_d`` a filtered
   difference reset at each switch, in which a plan's CoM acceleration replaces the
   differenced CoM velocity target.
4. The passivity-based law projected through the stance contact (:mod:`sim.passivity`),
   limits applied last, non-finite torques rejected.

Its settings live in :mod:`sim.controller_config` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from core.errors import SolverError
from core.types import LEFT, PlanSegment
from sim.controller_config import REANCHOR_ITERATIONS, ControllerConfig, standing_segment
from sim.gait import DOUBLE, SINGLE, GaitConfig, Segment, WalkPlan
from sim.ik import WholeBodyIK
from sim.passivity import PassivityLaw, RobotDescription
from sim.plan_coupling import PlanFollower, interpolate
from sim.rate_filter import DifferencedRate
from sim.tasks import (
    DeviationFilter,
    OutputKinematics,
    TaskTargets,
    desired_outputs,
    flatten,
)

__all__ = ["REANCHOR_ITERATIONS", "ControllerConfig", "LowLevelController", "RobotDescription",
           "standing_segment"]


class LowLevelController:
    """Tracks a :class:`sim.gait.WalkPlan` (or a standing posture) with IK + passivity control.

    Args:
        robot: The nominal model the controller believes in.
        gait: The gait settings (swing height, landing speed, CoM height).
        config: Gains and thresholds.
    """

    def __init__(self, robot: RobotDescription, gait: GaitConfig, config: ControllerConfig):
        self.robot, self.gait, self.cfg = robot, gait, config
        m = robot.pin_model
        self.model, self.data = m, m.createData()
        self.ik = WholeBodyIK(m, robot.sole_frames, config.ik)
        self.sole_ids = self.ik.sole_ids
        self.weight = float(pin.computeTotalMass(m)) * 9.81
        self.targets = TaskTargets.empty()
        self._kin = OutputKinematics()
        self.y_act = np.zeros(12)
        self.v_tasks = np.zeros(18)
        self.qd_d = np.zeros(18)
        self._qdd = DifferencedRate(18, config.dt, config.qdd_filter)
        self.qdd_d = self._qdd.rate
        self.deviation = DeviationFilter(config.plan_filter or config.plan_release,
                                         config.plan_deviation_limit, config.dt)
        """The planner's bounded CoM deviation from the nominal (stance frame): the plan's
        own with ``plan_filter`` 0 (its return to the nominal, when plans stop, low-passed
        with ``plan_release``), else low-passed with ``plan_filter``."""
        self.follower = PlanFollower(config.plan_blend, config.dt)
        """The plan-to-target coupling of ``plan_filter`` 0 (replans blended)."""
        self._com_acc = np.zeros(2)
        self._rhs_jump = np.zeros(18)
        self._v_com = np.zeros(3)  # world CoM target velocity of the last tick
        self._v_com_prev = np.zeros(3)
        self._qd_corr = np.zeros(18)  # running J^-1 (differenced - planned) CoM velocity
        self._qd_fed = np.zeros(18)
        self._deviating = False  # the deviation may be non-zero (else its update is a no-op)
        self.com_excitation = None
        """Optional t -> (offset (2,), rate (2,)) added to the CoM xy target while a walk
        plan runs: the collection walks' excitation (:mod:`sim.excitation`) [m, m/s]."""
        self.excitation_offset = np.zeros(2)
        """The excitation offset applied at the last tick (zero when none) [m]."""
        self.com_offset = np.zeros(2)
        """(2,) measured minus model CoM xy relative to the stance sole (stance frame) at the
        last :meth:`outputs` [m]: what turns a plan in measured coordinates into a target."""
        self._eta_meas = np.zeros(6)
        self._eta_xy = (self._eta_meas[0:2], self._eta_meas[3:5])  # CoM xy rel. LEFT, RIGHT
        self._y_xy = self.y_act[0:2]
        self._have_eta = False
        self._frame: tuple = (None,)
        self.law = PassivityLaw(robot, config.Lambda, config.K_D, config.torque_limit,
                                config.K_D_base, config.K_D_stance, config.K_D_swing,
                                config.contact_moment_length, config.zmp_split)
        self.plan: WalkPlan | None = None
        self.next_plan: WalkPlan | None = None
        self.last_step: Segment | None = None
        self.seg_index = 0
        self.segment: Segment = standing_segment(LEFT, np.zeros(3))
        self.stance = LEFT
        self.t_seg = 0.0
        self.phase = 0.0
        self.step_index = 0
        self.anchor = pin.SE3.Identity()
        self.swing_start = np.zeros(3)
        self.ik_residual = 0.0
        self._reanchored = False
        self.touchdown = False

    # ----------------------------------------------------------------- state changes
    def _anchor_feet(self, q: np.ndarray, stance: int) -> None:
        self._reanchored = True  # the IK's warm start no longer matches the stance frame
        pin.framesForwardKinematics(self.model, self.data, q)
        self.anchor = flatten(self.data.oMf[self.sole_ids[stance]])
        other = self.data.oMf[self.sole_ids[1 - stance]].translation
        self.swing_start = self.anchor.rotation.T @ (other - self.anchor.translation)
        self.stance = stance

    def _swing_from(self, q: np.ndarray) -> None:
        """Swing start = the measured other sole, in the current stance frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        other = self.data.oMf[self.sole_ids[1 - self.stance]].translation
        self.swing_start = self.anchor.rotation.T @ (other - self.anchor.translation)

    def hold(self, q: np.ndarray, t: float, stance: int = LEFT, com_rel=None,
             warm: bool = False) -> None:  # fmt: skip
        """Stands still: anchors at the measured feet and holds the CoM (default: where it is).

        Args:
            q: (19,) measured configuration.
            t: Device time [s].
            stance: Reference foot of the standing frame.
            com_rel: (3,) CoM target relative to the stance sole [m]; default the measured CoM.
            warm: The stance frame stays and the IK goes on from its last solution (the
                end of a walk plan: the feet were anchored at the last touchdown) instead of
                re-anchoring at the measured soles and starting from ``q``: on the realistic
                plant's soft gains the measured posture can be far from the commanded one (a
                sole on its edge: 0.3 rad), and a Newton step from there to flat soles
                exceeded the IK's bound (a fall at the end of a stop).
        """
        if not warm or stance != self.stance:
            self._anchor_feet(q, stance)
        if com_rel is None:
            com = pin.centerOfMass(self.model, self.data, q)
            com_rel = self.anchor.rotation.T @ (com - self.anchor.translation)
        self.plan, self.next_plan, self.seg_index = None, None, 0
        self.law.moment_length = self.cfg.standing_moment_length
        self.segment = standing_segment(stance, com_rel)
        self.t_seg, self.phase = t, 0.0
        if not warm:
            self.ik.reset(q)
        self.deviation.reset()
        self.follower.stop()
        self._deviating = False
        self._reset_filter()

    def follow(self, plan: WalkPlan, t: float, q: np.ndarray) -> None:
        """Starts executing ``plan`` from its first segment now."""
        self.plan, self.next_plan, self.seg_index = plan, None, 0
        self.law.moment_length = self.cfg.contact_moment_length
        self.segment = plan.segments[0]
        self._anchor_feet(q, self.segment.stance)
        self.t_seg, self.phase = t, 0.0
        self._reset_filter()

    def switch_plan(self, plan: WalkPlan, t: float, q: np.ndarray) -> None:
        """Continues with ``plan`` now, in the current stance frame (a stop in double support:
        the feet stay where they are anchored, the IK goes on from its last solution)."""
        self.plan, self.next_plan, self.seg_index = plan, None, 0
        self.segment = plan.segments[0]
        self.t_seg, self.phase = t, 0.0
        self._reset_filter()

    def replace_plan(self, plan: WalkPlan) -> None:
        """Continues with ``plan`` (from its first segment) at the next segment boundary."""
        self.next_plan = plan

    @property
    def remaining_segments(self) -> int:
        """Segments of the current plan after the current one (0 when standing)."""
        return 0 if self.plan is None else len(self.plan.segments) - 1 - self.seg_index

    @property
    def finished(self) -> bool:
        """Whether the walk plan is done (holding the final posture)."""
        return self.plan is None

    def _reset_filter(self) -> None:
        self._qd_corr[:] = 0.0
        self._qdd.restart(self.qd_d)

    def _advance(self, t: float, q: np.ndarray, forces: np.ndarray) -> None:
        seg = self.segment
        finite = math.isfinite(seg.duration)
        self.phase = min((t - self.t_seg) / seg.duration, 1.0) if finite else 0.0
        self.touchdown = False
        if self.plan is None:
            return
        if seg.kind == SINGLE:
            f_sw = forces[1 - self.stance]
            if not (
                self.phase > self.cfg.switch_min_phase
                and f_sw > self.cfg.switch_force * self.weight
            ):
                return
            self.touchdown = True
            self.last_step = seg
            self.step_index += 1
        elif self.phase < 1.0:
            return
        self._next_segment(t, q)

    def _next_segment(self, t: float, q: np.ndarray) -> None:
        if self.next_plan is not None:
            self.plan, self.next_plan, self.seg_index = self.next_plan, None, -1
        plan = self.plan
        assert plan is not None
        self.seg_index += 1
        if self.seg_index >= len(plan.segments):
            seg = self.segment
            # Plan done: stand with the CoM where the final double support put it.
            self.hold(q, t, seg.stance, seg.com_at(1.0)[0], warm=True)
            return
        prev, self.segment = self.segment, plan.segments[self.seg_index]
        if self.touchdown or self.segment.stance != prev.stance:
            self._anchor_feet(q, self.segment.stance)  # re-anchor at touchdown only
        else:
            self._swing_from(q)
        self.t_seg, self.phase = t, 0.0
        self._reset_filter()

    # ----------------------------------------------------------------- control law
    def _planner_com(self, plan: PlanSegment | None, t: float):
        """The plan's CoM xy position, velocity and acceleration at ``t`` in the stance
        frame (:func:`sim.plan_coupling.interpolate`), or None where no plan covers ``t``."""
        if plan is None or not plan.covers(t):
            return None
        p, v, a = interpolate(plan, t, 0 if self.stance == LEFT else 3)
        Rt = self.anchor.rotation.T[:2, :2]
        return Rt @ p, Rt @ v, Rt @ a

    def _couple(self, tgt: TaskTargets, plan: PlanSegment, t: float) -> bool:
        """The paper's coupling: the plan's interpolated CoM xy and velocity become the IK
        targets (replans blended, :class:`sim.plan_coupling.PlanFollower`), the deviation
        from the nominal bounded per axis (safety clip). Returns whether the plan's
        acceleration feeds qdd_d (not on a tick held at the bound)."""
        dev, f = self.deviation, self.follower
        j = 0 if self.stance == LEFT else 3
        Rt = self.anchor.rotation.T[:2, :2]
        off = self.com_offset

        def sample(pl: PlanSegment):
            p, v, a = interpolate(pl, t, j)
            return Rt @ p - off, Rt @ v, Rt @ a

        f.follow(plan, sample, (tgt.y[0:2] + dev.d, tgt.yd[0:2] + dev.d_dot))
        np.subtract(f.pos, tgt.y[0:2], out=dev.d)
        np.subtract(f.vel, tgt.yd[0:2], out=dev.d_dot)
        over = np.abs(dev.d) > dev.limit
        dev.clipped = clipped = bool(over.any())
        dev.planned_ticks += 1
        dev.clipped_ticks += clipped
        if clipped:  # at the bound: no motion further out, no plan acceleration
            np.clip(dev.d, -dev.limit, dev.limit, out=dev.d)
            dev.d_dot[over & (dev.d * dev.d_dot > 0.0)] = 0.0
        tgt.y[0:2] += dev.d
        tgt.yd[0:2] += dev.d_dot
        self._com_acc[:] = f.acc
        return not clipped

    def _feed_rate(self, planned: bool) -> np.ndarray:
        """qdd_d: the low-passed difference of qd_d, where a plan drives the CoM with the
        plan's own acceleration in place of the differenced CoM target velocity.

        The CoM velocity target jumps a little at each 100 Hz replan; its difference would
        put a spike into the feedforward. On planned ticks the difference is corrected by
        ``J^-1 [.., (v_k - v_k-1) - a_k dt, ..]`` (the CoM rows of this tick's IK Jacobian),
        accumulated into the signal that is differenced: the CoM part of qdd_d is then
        ``J^-1 a_plan`` plus the (smooth) change of J^-1, the other tasks' part unchanged.
        """
        R = self.anchor.rotation[:, 0:2]
        np.dot(R, self.targets.yd[0:2], out=self._v_com)
        if planned:
            rhs = self._rhs_jump
            np.subtract(self._v_com, self._v_com_prev, out=rhs[12:15])
            rhs[12:15] -= self.cfg.dt * (R @ self._com_acc)
            _, _, x, info = _dgesv(self.ik.J, rhs)
            if info != 0:
                raise SolverError("IK Jacobian is singular", info=info)
            self._qd_corr += x
        self._v_com_prev[:] = self._v_com
        np.subtract(self.qd_d, self._qd_corr, out=self._qd_fed)
        return self._qdd.update(self._qd_fed)

    def update(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        forces: np.ndarray,
        plan: PlanSegment | None = None,
        eta_measured: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control tick.

        Args:
            t: Device time [s].
            q: (19,) measured configuration (Pinocchio convention).
            v: (18,) measured generalized velocity (Pinocchio convention).
            forces: (2,) LEFT and RIGHT sole normal forces [N].
            plan: Optional planner segment; its CoM xy is tracked where it covers ``t``.
            eta_measured: (6,) the measured eta of this tick [m] (the plant's CoM, the frame a
                planner plans in); :meth:`outputs` compares it with this controller's model
                CoM at the same ``q``, and the next plans are shifted by that offset. ``None``:
                plans are taken as model CoM.

        Returns:
            (12,) joint torques [N m] (a reused buffer).

        Raises:
            SolverError: the IK cannot reach the targets.
        """
        self._advance(t, q, forces)
        if eta_measured is not None:
            self._eta_meas[:] = eta_measured
        self._have_eta = eta_measured is not None
        covered = plan is not None and plan.covers(t)
        tgt = desired_outputs(
            self.targets, self.segment, self.phase, self.gait, self.swing_start
        )
        if self.cfg.touchdown_search and self.phase >= 1.0 and self.segment.kind == SINGLE:
            self._search_ground(tgt, t)
        dev = self.deviation
        plan_acc = False  # this tick's CoM acceleration is the plan's
        direct = self.cfg.plan_filter == 0.0
        if direct and not covered:
            self.follower.stop()
        if covered and direct and self._awaiting_touchdown:
            # The plan is timed for a switch at the nominal step end; past it (phase frozen at
            # 1) it would carry the CoM on into the next step. Hold the target where it is, as
            # the nominal's frozen phase does (paper: the plan point of the current phase);
            # after the touchdown the follower blends from here into the plans again.
            self.follower.stop()
            dev.d_dot[:] = 0.0
            dev.planned_ticks += 1
            dev.clipped = False
            tgt.y[0:2] += dev.d
            self._deviating = True
        elif covered and direct:  # the paper's coupling
            plan_acc = self._couple(tgt, plan, t)
            self._deviating = True
        elif covered or self._deviating:
            com = self._planner_com(plan, t) if covered else None
            # Low-passed deviation (plan_filter > 0), or the return to the nominal after
            # the last plan (critically damped, from where the plan left the target).
            dev.update(None if com is None else com[0] - self.com_offset - tgt.y[0:2])
            tgt.y[0:2] += dev.d
            tgt.yd[0:2] += dev.d_dot
            # Back at exactly zero and at rest, an update without a plan changes nothing.
            self._deviating = com is not None or bool(dev.d.any() or dev.d_dot.any())
        else:
            dev.clipped = False  # what an update from rest without a plan would report
        if self.com_excitation is not None and self.plan is not None:
            off, rate = self.com_excitation(t)
            tgt.y[0:2] += off
            tgt.yd[0:2] += rate
            self.excitation_offset[:] = off
        else:
            self.excitation_offset[:] = 0.0
        kin = self._kin
        kin.targets(self.anchor, tgt.y, tgt.yd, self.v_tasks)
        n_iter = REANCHOR_ITERATIONS if self._reanchored else None
        self._reanchored = False
        res = self.ik.solve(
            self.stance, self.anchor, kin.M_swing, kin.com, kin.R_pelvis, self.v_tasks, n_iter
        )
        self.ik_residual = res.residual
        self.qd_d[:] = self.ik.vel
        qdd = self._feed_rate(plan_acc)
        return self.law.torques(
            q, v, res.q, self.qd_d, qdd, self.stance, self.segment.kind == DOUBLE
        )

    def _search_ground(self, tgt: TaskTargets, t: float) -> None:
        """Late for touchdown: the swing sole target goes on down at the landing speed."""
        speed, depth = self.gait.landing_speed, self.cfg.touchdown_search
        late = t - self.t_seg - self.segment.duration
        down = min(speed * late, depth)
        tgt.y[8] -= down
        if down < depth:
            tgt.yd[8] = -speed

    @property
    def _awaiting_touchdown(self) -> bool:
        """A single-support step past its nominal end, its phase frozen at 1 [-]."""
        return self.segment.kind == SINGLE and self.phase >= 1.0

    @property
    def nonfinite(self) -> bool:
        """The last torque was non-finite and was rejected (the last finite one held)."""
        return self.law.nonfinite

    @property
    def limited(self) -> bool:
        """The last torque hit the clip."""
        return self.law.limited

    @property
    def tau_last_good(self) -> np.ndarray:
        """(12,) the last finite torque [N m]."""
        return self.law.tau_last_good

    def outputs(self, q: np.ndarray) -> np.ndarray:
        """(12,) measured task outputs in the current stance frame.

        Uses the kinematics :meth:`update` computed at the measured ``q``: call it right after
        :meth:`update` with the same ``q``.
        """
        law, y, frame = self.law, self.y_act, self._frame  # law: kinematics at the measured q
        if frame[0] is not self.anchor:  # views of the stance frame, made once per anchor
            Rt = self.anchor.rotation.T
            frame = self._frame = (self.anchor, Rt, self.anchor.translation, Rt[:2, :2])
        self._kin.actual_outputs(y, frame[1], frame[2], law.com, law.pelvis.rotation,
                                 law.sole_frames[1 - self.stance])
        if self._have_eta:
            self.com_offset[:] = frame[3] @ self._eta_xy[self.stance]
            self.com_offset -= self._y_xy
        return y
