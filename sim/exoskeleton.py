"""The simulated exoskeleton: MuJoCo plant + 1 kHz low-level controller + operating modes.

Modes (``ExoState.mode``):

* ``idle``: after construction or a reset, holding the posture it stands in;
* ``walking``: following the nominal walk plan (extended step by step while walking), with the
  CoM xy from a submitted :class:`core.types.PlanSegment` where one covers the current time;
* ``stopping``: finishing the current step, a closing step, then double support;
* ``standing``: the walk is over, holding the final posture;
* ``estop``: like stopping (a controlled stop to stand) with :attr:`Fault.ESTOP` latched; once
  the device stands the mode is ``standing`` and the fault stays latched (an E-STOP while idle
  or standing latches the fault and leaves the mode as it is), so ``idle``/``standing`` always
  means "stands: a reset is accepted";
* ``fallen``: the fall detector fired (CoM too low or trunk tilted too far), or the IK could
  not reach its targets (the paper counts IK infeasibility as a failure); torques are zero
  and :attr:`Fault.FALL` is latched until ``reset`` (which also puts the device back up).

Other latched faults: :attr:`Fault.NONFINITE` (a non-finite torque was rejected) and
:attr:`Fault.LIMIT` (torque saturation: the controller's clip lasting
``ExoConfig.limit_persistence``, or one drive's own limit, :attr:`sim.plant.Plant.drive_cut`,
lasting ``ExoConfig.drive_limit_persistence``).

Commands (:meth:`SimulatedExoskeleton.command`): ``start``, ``stop``, ``estop``, ``reset``,
``set_step_length`` (value [m]), ``set_speed`` (value [m/s], step length = speed x duration),
``push`` (force [N], duration [s], direction; pushes expire, a reset ends them), ``profile`` (a
shipped name or a :class:`UserProfile`; only while not walking).
A refused command raises :class:`core.errors.FaultError` or :class:`core.errors.ConfigError`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from core.errors import ConfigError, FaultError, SolverError
from core.reference import GaitReference
from core.types import ExoState, Fault, PlanSegment
from sim.controller import ControllerConfig, LowLevelController, RobotDescription
from sim.estimator import StateEstimator
from sim.exo_settings import ExoConfig, FallConfig
from sim.gait import (
    DOUBLE,
    SINGLE,
    GaitConfig,
    WalkPlan,
    plan_walk,
    stopping_schedule,
    walking_schedule,
)
from sim.gait_library import gait_config_for, nominal_gait
from sim.gait_return import return_to_stand
from sim.model import ExoModel, build_model
from sim.plant import Plant, PlantOptions
from sim.plant_presets import controller_for
from sim.profile import UserProfile, load_profile
from sim.push import Push, PushSchedule

__all__ = ["CHUNK_STEPS", "WALKING_MODES", "ExoConfig", "FallConfig", "SimulatedExoskeleton"]

WALKING_MODES = ("walking", "stopping", "estop")
CHUNK_STEPS = 6
"""Steps planned at a time while walking; the plan is extended before it runs out [-]."""
MAX_STEP_LENGTH = 0.25
"""Longest step a command may ask for [m]."""
_BASE_FROM_PIN_Q = np.array([0, 1, 2, 6, 3, 4, 5])
"""Pinocchio q (pelvis xyz, quaternion xyzw) -> ExoState.base (xyz, quaternion wxyz)."""


def _model(profile_or_model: ExoModel | UserProfile | str) -> ExoModel:
    if isinstance(profile_or_model, ExoModel):
        return profile_or_model
    if isinstance(profile_or_model, str):
        profile_or_model = load_profile(profile_or_model)
    return build_model(profile_or_model)


class SimulatedExoskeleton:
    """Plant + controller + modes, advanced one 1 ms tick at a time.

    Args:
        profile_or_model: A profile name, a :class:`UserProfile` or a built :class:`ExoModel`
            (the plant's physics; e.g. a randomized model).
        controller_model: The model the controller believes in (default: the plant's; pass
            the nominal model when the plant is randomized).
        config: Step length, duration and fall thresholds.
        plant_options: Plant options (noise, delay, torque limits...).
        controller_config: Gains of the low-level controller (default: the ones tuned for
            the plant, :func:`sim.plant_presets.controller_for`).
        pushes: External pushes on the torso.
    """

    def __init__(
        self,
        profile_or_model: ExoModel | UserProfile | str = "default",
        controller_model: ExoModel | None = None,
        config: ExoConfig | None = None,
        plant_options: PlantOptions | None = None,
        controller_config: ControllerConfig | None = None,
        pushes: PushSchedule | None = None,
    ) -> None:
        self.config = config or ExoConfig()
        self.plant_options = plant_options or PlantOptions()
        self.controller_config = controller_config or controller_for(self.plant_options)
        self._build(_model(profile_or_model), controller_model, pushes)

    def _build(self, model: ExoModel, controller_model: ExoModel | None, pushes,
               t0: float = 0.0, seq0: int = 0) -> None:
        self.model = model
        self.controller_model = cm = controller_model or model
        self.plant = Plant(model, self.plant_options, pushes)
        if t0:
            self.plant.reset_standing(t=t0)  # a rebuilt device keeps its clock running
        self.dt = self.plant_options.timestep
        robot = RobotDescription(
            cm.pin_model, cm.sole_sites, cm.lower_limits, cm.upper_limits,
            cm.velocity_limits, cm.torque_limits,
        )
        self.gait = gait_config_for(cm, self.config.step_length, self.config.duration)
        self.ctl = LowLevelController(robot, self.gait, replace(self.controller_config))
        self.estimator = None if self.plant.sensors is None else StateEstimator(
            cm.pin_model, cm.sole_sites, self.controller_config.estimator, self.dt)
        """The device's state estimator (realistic plant), or None (the controller reads
        the plant's state)."""
        self.com_stand = float(self.plant.ground_truth().com[2])
        self.mode = "idle"
        self.faults = 0
        self.seq = seq0
        self.plan_segment: PlanSegment | None = None
        self._pending: str | None = None
        self._last_seg: Any = None
        self.touchdowns: list[tuple[float, bool]] = []
        """(achieved step length [m], full step) of every touchdown since construction."""
        self._limited_ticks = 0
        self._drive_run = np.zeros(12, dtype=np.int64)
        """(12,) ticks each joint's drive has cut its command without a break [-]."""
        self._drive_cutting = False
        self._meas = m = self._measure(restart=True)
        self.ctl.hold(m.q, m.t)

    # ------------------------------------------------------------------ commands
    def command(self, kind: str, **kwargs: Any) -> None:
        """Executes an operator command (see the module docstring)."""
        if kind == "start":
            self._start()
        elif kind in ("stop", "estop"):
            self._stop(estop=kind == "estop")
        elif kind == "reset":
            self._reset()
        elif kind == "set_step_length":
            self._set_step_length(float(kwargs["value"]))
        elif kind == "set_speed":
            self._set_speed(float(kwargs["value"]))
        elif kind == "push":
            direction = np.asarray(kwargs.get("direction", (-1.0, 0.0, 0.0)), float)
            norm = float(np.linalg.norm(direction))
            if not norm > 0:
                raise ConfigError("push direction must be a non-zero 3-vector")
            force = float(kwargs["force"]) * direction / norm
            self.apply_push(force, float(kwargs.get("duration", 0.1)))
        elif kind == "profile":
            if self.mode in WALKING_MODES:
                raise FaultError("stop walking before changing the profile")
            model = _model(kwargs["name"])  # a name or a UserProfile
            self._build(model, None, None, t0=self.plant.time, seq0=self.seq)
        else:
            raise ConfigError(f"unknown command {kind!r}")

    def _stop(self, estop: bool) -> None:
        """Finish the step, close, stand (``estop`` also latches :attr:`Fault.ESTOP`)."""
        if estop:
            self.faults |= Fault.ESTOP
        ctl = self.ctl
        if self.mode in WALKING_MODES and ctl.plan is not None and ctl.remaining_segments == 0:
            self.mode = "estop" if estop else "stopping"  # the final double support: standing
        elif self.mode in WALKING_MODES and ctl.segment.kind == DOUBLE and ctl.plan is not None:
            # Before the first step: the ZMP goes back to the midpoint from where the weight
            # shift took it (holding the CoM where it was cancelled its velocity in one tick:
            # the IK failed, the device fell; sim.gait_return).
            m = self._meas
            ctl.switch_plan(return_to_stand(self.gait, ctl.plan, ctl.segment, m.t), m.t, m.q)
            self._pending = None
            self.mode = "estop" if estop else "stopping"
        elif self.mode in WALKING_MODES:
            self._pending = "stop"
            self.mode = "estop" if estop else "stopping"

    def _set_speed(self, speed: float) -> None:
        """Walking speed [m/s]: the step length that covers it at this step duration."""
        top = MAX_STEP_LENGTH / self.gait.duration
        if not 0.0 <= speed <= top:  # also refuses nan
            raise ConfigError(
                f"walking speed must lie in [0, {top:.3g}] m/s (step length up to "
                f"{MAX_STEP_LENGTH:g} m over {self.gait.duration:g} s steps), got {speed:g} m/s"
            )
        self._set_step_length(speed * self.gait.duration)

    def _set_step_length(self, length: float) -> None:
        """New step length [m] from the next step on (or for the next walk)."""
        if not 0.0 <= length <= MAX_STEP_LENGTH:
            raise ConfigError(f"step length must lie in [0, {MAX_STEP_LENGTH:g}] m, got {length:g}")
        self.gait = replace(self.gait, step_length=length)
        if self.mode == "walking":
            self._pending = "replan"

    def apply_push(self, force: np.ndarray, duration: float = 0.1, start: float | None = None):
        """Pushes the torso with ``force`` (3,) [N, world] for ``duration`` [s] from ``start``
        (default now)."""
        old = self.plant.pushes or PushSchedule()
        now = self.plant.time
        t0 = now if start is None else start
        push = Push(t0, duration, tuple(float(x) for x in force))
        self.plant.pushes = PushSchedule((*old.active(now).pushes, push), old.staircase)

    def submit_plan(self, plan: PlanSegment) -> None:
        """Hands a planner segment to the controller (its CoM xy is tracked where it covers
        the device time; outside it the nominal reference serves)."""
        self.plan_segment = plan

    def _start(self) -> None:
        if self.faults & (Fault.FALL | Fault.ESTOP):
            raise FaultError(f"faults 0x{self.faults:x} latched: send reset first",
                             faults=self.faults)
        if self.mode not in ("idle", "standing"):
            return
        m = self._meas
        feet = m.sole_pos[:, :2].copy()
        stance = self.gait.first_stance
        specs = walking_schedule(self.gait, feet, CHUNK_STEPS, stance)
        # The CoM's height above the stance sole, not above z = 0: the estimator's leg odometry
        # drifts in z (about 1.3 mm/s walking), and a start after a walk blended the CoM target
        # from a height centimetres off (LIMIT at the start, falls in the console).
        start = m.com.copy()
        start[2] -= float(m.sole_pos[stance, 2])
        plan = plan_walk(self.gait, specs, feet, start_com=start, t0=m.t)
        self.ctl.follow(plan, m.t, m.q)
        self.mode = "walking"

    def _reset(self) -> None:
        if self.mode in WALKING_MODES and not self.ctl.finished:  # e.g. an e-stop's stop
            raise FaultError(f"reset refused while the {self.mode} stop is still running: wait "
                             "until the device stands, then reset")  # fmt: skip
        if self.mode == "fallen":
            self.plant.reset_standing(t=self.plant.time)  # device time runs on (monotonic)
        self.faults = 0
        self._limited_ticks = 0  # the saturation before the fall must not re-latch LIMIT
        self._drive_run[:] = 0
        self._drive_cutting = False
        self.plan_segment = None
        self._pending = None
        if self.plant.pushes is not None:  # a reset ends the pushes (a staircase goes on)
            self.plant.pushes = PushSchedule((), self.plant.pushes.staircase)
        self._meas = m = self._measure(restart=self.mode == "fallen")
        self.ctl.hold(m.q, m.t)
        self.mode = "idle"

    # ------------------------------------------------------------------ planning
    def _continuation(self) -> WalkPlan | None:
        """The plan that follows the current single-support step, if one is due: a stop, a
        new step length, or more steps when the current plan is about to close."""
        ctl, plan, seg = self.ctl, self.ctl.plan, self.ctl.segment
        if plan is None or seg.kind != SINGLE or ctl.next_plan is not None:
            return None
        remaining = ctl.remaining_segments
        if self._pending == "stop" and remaining <= 2:
            self._pending = None  # already closing: the plan ends standing anyway
            return None
        if self._pending is None and (self.mode != "walking" or remaining > 3):
            return None
        feet = np.empty((2, 2))
        feet[seg.stance] = seg.stance_foot
        feet[1 - seg.stance] = seg.swing_target
        nxt = 1 - seg.stance
        if self._pending == "stop":
            specs = stopping_schedule(self.gait, feet, nxt)
        else:
            specs = walking_schedule(self.gait, feet, CHUNK_STEPS, nxt, start=False)
        t_end = seg.t0 + seg.duration
        self._pending = None
        return plan_walk(self.gait, specs, feet, com0=plan.com_state(t_end), t0=t_end)

    # ------------------------------------------------------------------ the tick
    def tick(self) -> ExoState:
        """Advances 1 ms: control on the last measurement, step, measure.

        Returns:
            The :class:`ExoState` measured after the step (time ``t`` is the new device
            time; ``tau`` the torques applied during the step). A fresh object every tick.
        """
        m = self._meas
        if self.mode == "fallen":
            tau = np.zeros(12)
        else:
            if self.ctl.segment is not self._last_seg or self._pending is not None:
                self._on_new_segment()
            plan = self.plan_segment if self.mode == "walking" else None
            try:
                tau = self.ctl.update(m.t, m.q, m.v, m.sole_normal, plan, m.eta)
            except SolverError:
                self._fall()
                tau = np.zeros(12)
            else:
                self.ctl.outputs(m.q)  # y_act for the tracking error
            if self.ctl.touchdown:
                self._on_touchdown(m)
            if self.ctl.nonfinite:
                self.faults |= Fault.NONFINITE
            self._limited_ticks = self._limited_ticks + 1 if self.ctl.limited else 0
            if self._limited_ticks * self.dt >= self.config.limit_persistence:
                self.faults |= Fault.LIMIT
            if self.plant.drive_saturated or self._drive_cutting:  # of the last tick
                self._count_drive_cuts()
            if self.mode in WALKING_MODES and self.ctl.finished:
                self.mode = "standing"  # an E-STOP's latch stays in the faults
        self.plant.step(tau)
        self.seq += 1
        self._check_fall()
        self._meas = self._measure()
        return self._state(self._meas, tau)

    def _count_drive_cuts(self) -> None:
        """Per joint, the drive's unbroken run of cut commands; a long one latches LIMIT."""
        cut, run = self.plant.drive_cut_view, self._drive_run
        np.add(run, cut, out=run)
        np.multiply(run, cut, out=run)  # a tick without a cut ends the run
        self._drive_cutting = bool(cut.any())
        if run.max() * self.dt >= self.config.drive_limit_persistence:
            self.faults |= Fault.LIMIT

    def _measure(self, restart: bool = False):
        """What the controller sees now: the plant's state (ideal plant) or the estimate from
        the device's sensors (``restart``: the estimator starts over, device at rest)."""
        if self.estimator is None:
            return self.plant.measure()
        readings = self.plant.sense()
        est = self.estimator
        if not restart and readings.t == est.meas.t:
            return est.meas  # this tick's estimate exists (e.g. a reset command)
        m = (est.reset if restart else est.update)(readings, self.plant.delivered_torque)
        return self.plant.perturb(m)

    def _on_new_segment(self) -> None:
        self._last_seg = self.ctl.segment
        nxt = self._continuation()
        if nxt is not None:
            self.ctl.replace_plan(nxt)

    @property
    def judged(self):
        """What the metrics judge a walk by: the plant's true state where the controller
        reads estimates (realistic plant), else what the controller reads (as before)."""
        return self.plant.ground_truth() if self.estimator is not None else self._meas

    def _on_touchdown(self, m) -> None:
        seg = self.ctl.last_step
        st = self.ctl.stance  # the foot that just landed
        m = self.plant.ground_truth() if self.estimator is not None else m
        length = float(m.sole_pos[st, 0] - m.sole_pos[1 - st, 0])
        # A full step moved the swing foot from behind the stance foot to ahead of it.
        full = seg is not None and seg.swing_start[0] < seg.stance_foot[0] - 1e-6 < (
            seg.swing_target[0] - 2e-6)
        self.touchdowns.append((length, full))

    def _check_fall(self) -> None:
        if self.mode == "fallen":
            return
        truth = self.plant.ground_truth()
        q = truth.q
        x, y = q[3], q[4]
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # pelvis z axis . world z
        low = truth.com[2] < self.config.fall.com_fraction * self.com_stand
        if low or cos_tilt < math.cos(self.config.fall.max_tilt):
            self._fall()

    def _fall(self) -> None:
        self.mode = "fallen"
        self.faults |= Fault.FALL

    def _state(self, m, tau: np.ndarray) -> ExoState:
        q, ctl = m.q, self.ctl
        force_l, force_r = m.sole_normal.tolist()
        return ExoState(
            t=m.t, seq=self.seq, stance=ctl.stance, phase=ctl.phase,
            step_index=ctl.step_index, eta=m.eta.copy(), mu=m.mu.copy(),
            com=m.com.copy(), cop=m.cop.copy(), foot_l=m.sole_pos[0].copy(),
            foot_r=m.sole_pos[1].copy(), force_l=force_l, force_r=force_r,
            base=q.take(_BASE_FROM_PIN_Q), q=q[7:].copy(), qd=m.v[6:].copy(),
            tau=np.array(tau, dtype=float), faults=self.faults, mode=self.mode,
        )

    @property
    def gait_reference(self) -> GaitReference:
        """The nominal periodic step at the current step length as 7th-order Bezier curves
        (for planners' references), from the gait library of the controller's model."""
        return nominal_gait(self.controller_model, self.gait.step_length,
                            self.gait.duration).reference

    @property
    def gait_config(self) -> GaitConfig:
        """The current gait settings (step length may have been changed by command)."""
        return self.gait
