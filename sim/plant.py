"""The MuJoCo plant: the exoskeleton with its user at 1 ms, measured every tick.

:class:`Plant` steps MuJoCo with joint torques and reports a :class:`Measurement` in the
controller's (Pinocchio) conventions. Sources of real-world mismatch are options of
:class:`PlantOptions`, all off by default:

* ``torque_limit``: actuator saturation, the commanded torques are clipped to it.
* ``noise``: Gaussian noise per channel on what the controller sees (:meth:`Plant.measure`).
* ``delay``: the controller sees the state of ``delay`` seconds ago (whole ticks).
* ``user_motion_*``: the user moves inside the device; the HAT's CoM (on the torso body)
  follows ``amplitude * sin(2 pi f t)``, done by moving the torso body's CoM (``body_ipos``)
  by ``m_hat / m_torso`` of that, so the whole-body CoM shifts by ``m_hat * shift / M``.
* ``actuation``/``contact`` (:mod:`sim.actuation`): torque lag and torque-speed envelope
  (per tick), joint Coulomb and viscous friction, ground friction and softness, and a
  series spring-damper in each hip's frontal plane (the plant's own MjModel, with two extra
  passive hinges; measurements keep the 19/18 layout of the rigid model: the encoders sit on
  the actuated joints and do not see the flexibility). ``joint_tau`` is the torque the
  actuators deliver (after lag and envelope, before joint friction).

Noise, delay and user motion never touch :meth:`Plant.ground_truth`, which metrics use.

With ``sensing`` set (the realistic plant), the controller does not read the state at all:
:meth:`Plant.sense` gives the device's raw sensor readings (:mod:`sim.sensors`: encoders,
IMU, load cells, each with its own delay and jitter, plus ``delay``), which the device's
state estimator (:mod:`sim.estimator`, run by :class:`sim.exoskeleton.SimulatedExoskeleton`
on the controller's model) turns into a :class:`Measurement`; ``noise`` is then added to that
estimate (:meth:`Plant.perturb`).

One step is ``mj_step2`` (actuation, constraint solve, implicitfast integration) followed by
``mj_step1`` (kinematics and collision of the new state): the measurement's kinematics (CoM,
sole poses) belong to the new state, its contact forces to the solve that produced it.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from core.errors import ConfigError, DataError
from sim import anthropometry as anth
from sim.actuation import TorquePath, plant_mj_model
from sim.contact import SoleContacts
from sim.convert import pin_to_mj_q, pin_to_mj_v
from sim.measurement import Measurement
from sim.model import ExoModel
from sim.plant_options import PlantOptions, SensorNoise
from sim.push import Push, PushSchedule, Staircase
from sim.sensors import SensorReadings, SensorSuite

__all__ = ["Measurement", "Plant", "PlantOptions", "Push", "PushSchedule", "SensorNoise",
           "Staircase"]


class Plant:
    """MuJoCo simulation of the exoskeleton with its user.

    Args:
        model: The model (its ``mj_model`` is copied when an option must modify it).
        options: Plant settings.
        pushes: External pushes on the torso, or None.
    """

    def __init__(self, model: ExoModel, options: PlantOptions | None = None,
                 pushes: PushSchedule | None = None) -> None:
        self.model = model
        self.options = options or PlantOptions()
        self.pushes = pushes
        opt = self.options
        m = plant_mj_model(model, opt.actuation, opt.contact)
        if m is None:
            m = model.mj_model
            if opt.user_moves or m.opt.timestep != opt.timestep:
                m = copy.deepcopy(m)
        if m.opt.timestep != opt.timestep:
            m.opt.timestep = opt.timestep
        self.mj_model = m
        self.data = mujoco.MjData(m)
        self._pelvis = m.body(model.pelvis_body).id
        self._torso = m.body(model.torso_body).id
        self._sites = np.array([m.site(s).id for s in model.sole_sites])
        jq = [int(m.jnt_qposadr[m.joint(n).id]) for n in model.joint_names]
        jv = [int(m.jnt_dofadr[m.joint(n).id]) for n in model.joint_names]
        self._q_idx = np.array([0, 1, 2, 4, 5, 6, 3, *jq])
        """Pinocchio q (19) from MuJoCo qpos (nq >= 19 with flexible hips)."""
        self._v_idx = np.array([0, 1, 2, 3, 4, 5, *jv])
        """Pinocchio-ordered qvel entries (18) in MuJoCo's qvel."""
        self._rigid = m.nq == 19
        d = self.data  # views into MjData's fixed buffers, bound once
        self._qpos, self._qvel = d.qpos, d.qvel
        self._qvel_lin, self._qvel_rest = d.qvel[:3], d.qvel[3:]
        self._v_rest_idx = self._v_idx[3:]
        self._joint_dofs = np.array(jv)
        self._qd = np.zeros(12)
        self._torque = TorquePath(opt.actuation, opt.timestep)
        self._lagged = opt.actuation.torque_time_constant > 0.0 or (
            opt.actuation.peak_torque is not None)
        self._cmd = np.zeros(12)
        self._R_pelvis = d.xmat[self._pelvis].reshape(3, 3)
        self._com = d.subtree_com[self._pelvis]
        self._contacts = SoleContacts(m, ("l_sole_geom", "r_sole_geom"),
                                      sole_sites=tuple(model.sole_sites))
        self._ctrl, self._site_xpos, self._site_xmat = d.ctrl, d.site_xpos, d.site_xmat
        self._tau = np.zeros(12)
        self._abs_cmd = np.zeros(12)
        self._over = np.zeros(12, dtype=bool)  # joints the static torque limit cut last
        self._clipped = False  # the static torque limit cut the last command
        self._cut_all = np.zeros(12, dtype=bool)
        self._push = np.zeros(3)
        self._limit = (None if self.options.torque_limit is None
                       else np.broadcast_to(np.asarray(self.options.torque_limit, float), (12,)))
        self._ipos0 = m.body_ipos[self._torso].copy()
        hat = anth.MASS_HAT * model.profile.mass
        if self.options.user_moves and hat <= 0.0:
            raise ConfigError(f"profile '{model.profile.name}' has no user inside the device: "
                              "user_motion_amplitude must be zero", field="user_motion_amplitude")
        self._motion = np.asarray(self.options.user_motion_amplitude) * (
            hat / m.body_mass[self._torso])
        self._moves = bool(self._motion.any())
        self._pushing = False  # a push force is set in xfrc_applied
        self._noisy = self.options.noise.any
        self._truth = Measurement()
        self._stale = True
        sensing = self.options.sensing
        self.sensors = None if sensing is None else SensorSuite(
            m, self.data, self._contacts, self._sites, model.sole_size, self._pelvis, sensing,
            self.options.delay, self.options.seed,
            [m.jnt_qposadr[m.joint(n).id] for n in model.joint_names])
        """The device's sensors (realistic plant), or None (the controller reads the state)."""
        self._sensed = -1  # sensor tick of the last sense()
        n = self.options.delay_steps if sensing is None else 0  # sensors delay themselves
        self._ring = [Measurement() for _ in range(n + 1)] if n > 0 else []
        self._k = 0
        self._seen = Measurement()
        self._rng = np.random.default_rng(self.options.seed)
        self.reset_standing()

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Device time [s]."""
        return float(self.data.time)

    def reset(self, q: np.ndarray, v: np.ndarray | None = None, t: float = 0.0) -> None:
        """Puts the plant at Pinocchio state (q (19,), v (18,)) at device time ``t`` [s], no
        torque (a reset of a running device passes its current time: device time never goes
        back)."""
        q = np.asarray(q, float)
        if q.shape != (19,) or not np.all(np.isfinite(q)):
            raise DataError(f"reset q must be 19 finite values, got shape {q.shape}")
        d = self.data
        mujoco.mj_resetData(self.mj_model, d)
        d.time = float(t)
        if self._rigid:
            pin_to_mj_q(q, d.qpos)
            d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
            if v is not None:
                pin_to_mj_v(q, np.asarray(v, float), d.qvel)
        else:  # flexible hips: the passive hinges start undeflected and at rest
            d.qpos[self._q_idx] = q
            d.qpos[3:7] = q[[6, 3, 4, 5]] / np.linalg.norm(q[3:7])
            if v is not None:
                d.qvel[self._v_idx] = pin_to_mj_v(q, np.asarray(v, float))
        self._tau[:] = 0.0
        self._clipped = False
        self._over[:] = False
        self._torque.reset()
        self._push[:] = 0.0
        self._pushing = False
        self.mj_model.body_ipos[self._torso] = self._ipos0
        mujoco.mj_forward(self.mj_model, d)
        self._read_contacts()
        self._stale = True
        for slot in self._ring:
            self._fill(slot)
        if self.sensors is not None:
            self.sensors.reset(d)
            self._sensed = -1

    def reset_standing(self, t: float = 0.0) -> None:
        """Puts the plant in the model's nominal standing pose, at rest, at time ``t`` [s]."""
        self.reset(self.model.q_stand, t=t)

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Advances one time step with joint torques ``tau`` (12,) [N m].

        Raises:
            DataError: ``tau`` has the wrong shape or non-finite entries (nothing is applied).
        """
        tau_in = np.asarray(tau, float)
        if tau_in.shape != (12,) or not np.isfinite(tau_in).all():
            raise DataError(f"plant torques must be 12 finite values, got {tau_in!r}")
        if self._lagged:
            np.copyto(self._cmd, tau_in)
            if self._limit is not None:
                self._clipped = self._cut(self._cmd)
                np.clip(self._cmd, -self._limit, self._limit, out=self._cmd)
            self._qvel.take(self._joint_dofs, out=self._qd)
            self._torque.apply(self._cmd, self._qd, self._tau)
        else:
            np.copyto(self._tau, tau_in)
            if self._limit is not None:
                self._clipped = self._cut(self._tau)
                np.clip(self._tau, -self._limit, self._limit, out=self._tau)
        m, d = self.mj_model, self.data
        self._ctrl[:] = self._tau
        if self.pushes is not None:
            self.pushes.force(d.time, out=self._push)
            d.xfrc_applied[self._torso, :3] = self._push
            self._pushing = True
        elif self._pushing:  # pushes were removed: stop pushing
            self._push[:] = 0.0
            d.xfrc_applied[self._torso, :3] = 0.0
            self._pushing = False
        mujoco.mj_step2(m, d)
        self._read_contacts()
        if self._moves:
            s = math.sin(2.0 * math.pi * self.options.user_motion_frequency * d.time)
            m.body_ipos[self._torso] = self._ipos0 + s * self._motion
        mujoco.mj_step1(m, d)
        self._stale = True
        if self.sensors is not None:
            self.sensors.sample()
        if self._ring:
            self._k = (self._k + 1) % len(self._ring)
            self._fill(self._ring[self._k])

    @property
    def joint_qpos_index(self) -> np.ndarray:
        """(12,) where the actuated joints' angles sit in ``data.qpos`` (``qpos[7:19]`` only for
        rigid hips: the flexible hips add two passive hinges), joint order [-]."""
        return self._q_idx[7:]

    @property
    def joint_dof_index(self) -> np.ndarray:
        """(12,) where the actuated joints' rates sit in ``data.qvel`` (and their generalized
        forces in ``qfrc_*``), joint order [-]."""
        return self._joint_dofs

    @property
    def hip_flex_angles(self) -> np.ndarray:
        """(2,) deflection of the LEFT and RIGHT hip flexibility [rad] (zeros when rigid)."""
        m = self.mj_model
        if self._rigid:
            return np.zeros(2)
        return np.array([self.data.qpos[m.jnt_qposadr[m.joint(f"{s}_hip_roll_flex").id]]
                         for s in ("l", "r")])

    def _cut(self, tau: np.ndarray) -> bool:
        """Whether the static torque limit cuts ``tau`` (12,) at some joint."""
        np.abs(tau, out=self._abs_cmd)
        return bool(np.greater(self._abs_cmd, self._limit, out=self._over).any())

    @property
    def drive_saturated(self) -> bool:
        """The actuators could not deliver the last command at some joint: the static torque
        limit or the torque-speed envelope cut it (a drive reports its current limiting; the
        ideal plant's drives never saturate) [-]."""
        return self._clipped or self._torque.saturated

    @property
    def drive_cut(self) -> np.ndarray:
        """(12,) joints whose last command the drives could not deliver (see
        :attr:`drive_saturated`), joint order; a fresh copy [-]."""
        return self.drive_cut_view.copy()

    @property
    def drive_cut_view(self) -> np.ndarray:
        """:attr:`drive_cut` in a buffer the next call overwrites (no allocation) [-]."""
        np.logical_or(self._over, self._torque.cut, out=self._cut_all)
        return self._cut_all

    @property
    def delivered_torque(self) -> np.ndarray:
        """(12,) torque the actuators delivered during the last step [N m] (a view)."""
        return self._tau

    def _read_contacts(self) -> None:
        self._contacts.read(self.data)

    # ------------------------------------------------------------------ measuring
    def _fill(self, out: Measurement) -> None:
        # Hot path (every tick): pre-bound views into MjData, one numpy call per field.
        d = self.data
        c = self._contacts
        out.t = float(d.time)
        self._qpos.take(self._q_idx, out=out.q)
        np.dot(self._R_pelvis.T, self._qvel_lin, out=out.v_lin)
        if self._rigid:
            out.v_rest[:] = self._qvel_rest
        else:
            self._qvel.take(self._v_rest_idx, out=out.v_rest)
        out.joint_tau[:] = self._tau
        self._site_xpos.take(self._sites, axis=0, out=out.sole_pos)
        self._site_xmat.take(self._sites, axis=0, out=out.sole_rot9)
        out.com[:] = self._com
        out.sole_normal[:] = c.normal
        out.sole_force[:] = c.force
        out.sole_cop[:] = c.cop
        c.total_cop(out.com_xy, out.cop)
        out.push[:] = self._push
        out.refresh_relative()

    def ground_truth(self) -> Measurement:
        """The true current state (no noise, no delay); refreshed in place, do not modify."""
        if self._stale:
            self._fill(self._truth)
            self._stale = False
        return self._truth

    def measure(self) -> Measurement:
        """What the controller sees: the state ``delay`` ago with sensor noise.

        Without delay and noise this is :meth:`ground_truth` itself (no copy).
        """
        if not self._ring and not self._noisy:
            return self.ground_truth()
        # with a delay, the oldest slot of the ring; otherwise the current state
        src = self._ring[(self._k + 1) % len(self._ring)] if self._ring else self.ground_truth()
        src.copy_into(self._seen)
        if self._noisy:
            self._add_noise(self._seen, self.options.noise)
        return self._seen

    def sense(self) -> SensorReadings:
        """The device's sensor readings of this tick (realistic plant; read once per tick:
        a second call in the same tick returns the same readings).

        Raises:
            ConfigError: the plant has no sensors (``PlantOptions.sensing`` is None).
        """
        if self.sensors is None:
            raise ConfigError("this plant has no sensor models (PlantOptions.sensing is None):"
                              " read measure() instead", field="sensing")
        if self._sensed != self.sensors.tick:
            self._sensed = self.sensors.tick
            self.sensors.read(self.time)
        return self.sensors.readings

    def perturb(self, s: Measurement) -> Measurement:
        """Adds the options' ``noise`` to a measurement in place (no-op without noise)."""
        if self._noisy:
            self._add_noise(s, self.options.noise)
        return s

    def _add_noise(self, s: Measurement, n: SensorNoise) -> None:
        rng = self._rng
        if n.joint_pos:
            s.q[7:] += rng.normal(0.0, n.joint_pos, 12)
        if n.joint_vel:
            s.v[6:] += rng.normal(0.0, n.joint_vel, 12)
        if n.base_linear_velocity:
            s.v[:3] += rng.normal(0.0, n.base_linear_velocity, 3)
        if n.base_angular_velocity:
            s.v[3:6] += rng.normal(0.0, n.base_angular_velocity, 3)
        if n.base_orientation:
            _rotate_xyzw(s.q[3:7], rng.normal(0.0, n.base_orientation, 3))
        if n.force:
            s.sole_normal += rng.normal(0.0, n.force, 2)
        if n.cop:
            s.sole_cop += rng.normal(0.0, n.cop, (2, 2))
            s.cop += rng.normal(0.0, n.cop, 2)
        if n.com:
            s.com += rng.normal(0.0, n.com, 3)
        s.refresh_relative()


def _rotate_xyzw(quat: np.ndarray, rotvec: np.ndarray) -> None:
    """Right-multiplies the (x, y, z, w) quaternion by a small body-frame rotation, in place."""
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return
    ax = rotvec / angle
    bx, by, bz = ax * math.sin(angle / 2)
    bw = math.cos(angle / 2)
    x, y, z, w = quat
    quat[:] = (
        w * bx + x * bw + y * bz - z * by,
        w * by - x * bz + y * bw + z * bx,
        w * bz + x * by - y * bx + z * bw,
        w * bw - x * bx - y * by - z * bz,
    )
