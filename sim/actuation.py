"""Actuation and contact realism applied to the MuJoCo plant (:mod:`sim.actuation_options`).

Three parts, each used only when its option is on (the ideal plant runs none of them):

* :class:`TorquePath`, every tick: the commanded torque reaches the joint through a first-order
  lag (exact zero-order-hold discretisation, ``tau += (1 - exp(-dt/T)) (tau_cmd - tau)``) whose
  state is then held inside the torque-speed envelope of each actuator: the peak torque up to
  the rated speed, falling linearly to zero at the no-load speed when the motor drives the
  joint (``tau * qd > 0``); braking torque keeps the peak. Holding the *state* in the envelope
  is what a saturating current loop does (no wind-up). No allocation per tick.
* :func:`plant_mj_model`, once: the plant's own ``MjModel`` with Coulomb friction (MuJoCo's
  ``frictionloss``, a friction constraint: it sticks below the friction torque and opposes
  motion with exactly that torque while sliding), viscous friction (``damping``, integrated
  implicitly), the ground's friction and softness (``geom_friction``, ``geom_solref``) and,
  optionally, a passive series spring-damper in each hip's frontal plane (an extra hinge in
  the MJCF, before the actuated hip roll; the controller's model stays rigid).
* :func:`contact_solref`: the MuJoCo (timeconst, dampratio) of a ground spring.

MuJoCo's soft contact behaves like ``r'' = -d b r' - d k r + (1 - d) a0`` with
``b = 2 / (dmax tc)`` and ``k = d / (dmax^2 tc^2 zeta^2)``: a damped oscillator of natural
frequency ``1 / (tc zeta)`` and damping ratio ``zeta`` (for ``d`` near ``dmax``), the same
for any mass. A spring ``K`` per contact point, ``n`` points carrying a mass ``M``,
oscillates at ``omega = sqrt(n K / M)``: hence ``tc = 1 / (omega zeta)``. The static sink is
not reproduced (MuJoCo's impedance carries ``d`` of the weight rigidly).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from sim import mjcf
from sim.actuation_options import CONTACT_POINTS, ActuationOptions, ContactOptions, per_joint

SOLE_GEOMS = ("l_sole_geom", "r_sole_geom")
FLOOR_GEOM = "floor"


def contact_solref(stiffness: float, damping_ratio: float, mass: float,
                   points: int = CONTACT_POINTS) -> tuple[float, float]:
    """MuJoCo solref (timeconst [s], dampratio [-]) of a ground spring.

    Args:
        stiffness: Stiffness per contact point [N/m].
        damping_ratio: Damping ratio of the contact [-].
        mass: Mass the contact carries [kg].
        points: Contact points sharing it [-].
    """
    omega = math.sqrt(points * stiffness / mass)
    return 1.0 / (omega * damping_ratio), damping_ratio


class TorquePath:
    """Commanded torque -> delivered joint torque, one call per tick (allocation-free).

    Args:
        options: Actuation settings (lag, torque-speed envelope).
        dt: Time step [s].
    """

    def __init__(self, options: ActuationOptions, dt: float) -> None:
        tc = options.torque_time_constant
        self.alpha = 1.0 - math.exp(-dt / tc) if tc > 0.0 else 1.0
        """Fraction of the command error closed per tick [-]."""
        self.peak = per_joint(options.peak_torque, "peak_torque")
        """(12,) peak torques [N m], or None (no envelope)."""
        self.state = np.zeros(12)
        """(12,) delivered torque [N m] (the lag's state)."""
        self.cut = np.zeros(12, dtype=bool)
        """(12,) joints whose torque the envelope cut in the last tick (a drive reports its
        current limiting: the device's LIMIT fault counts it) [-]."""
        self.saturated = False
        """Some joint's torque was cut in the last tick (``cut.any()``) [-]."""
        if self.peak is not None:
            rated = per_joint(options.rated_speed, "rated_speed")
            top = per_joint(options.no_load_speed, "no_load_speed")
            self._top = top
            self._slope = self.peak / (top - rated)  # [N m s/rad] of the voltage-limited part
            self._neg_peak = -self.peak
        self._w = np.zeros(12)
        self._lim = np.zeros(12)
        self._hi = np.zeros(12)
        self._lo = np.zeros(12)
        self._mask = np.zeros(12, dtype=bool)

    def reset(self) -> None:
        """No torque delivered (the lag starts from zero)."""
        self.state[:] = 0.0
        self.cut[:] = False
        self.saturated = False

    def envelope(self, qd: np.ndarray, hi: np.ndarray, lo: np.ndarray) -> None:
        """Largest and smallest deliverable torque at joint speeds ``qd`` (12,) into hi, lo."""
        w, lim = self._w, self._lim
        np.abs(qd, out=w)
        np.subtract(self._top, w, out=lim)
        lim *= self._slope  # motoring limit on the voltage-limited part
        np.clip(lim, 0.0, self.peak, out=lim)
        np.copyto(hi, self.peak)
        np.copyto(lo, self._neg_peak)
        np.greater(qd, 0.0, out=self._mask)  # driving forward: the positive side is limited
        np.copyto(hi, lim, where=self._mask)
        np.less(qd, 0.0, out=self._mask)
        np.negative(lim, out=lim)
        np.copyto(lo, lim, where=self._mask)

    def apply(self, command: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
        """Advances one tick: ``out`` (12,) gets the torque delivered during it [N m].

        Args:
            command: (12,) commanded torques [N m].
            qd: (12,) joint speeds at the start of the tick [rad/s].
            out: (12,) delivered torques (may not alias ``command``).
        """
        s = self.state
        if self.alpha < 1.0:
            np.subtract(command, s, out=out)
            out *= self.alpha
            s += out
        else:
            np.copyto(s, command)
        if self.peak is not None:
            self.envelope(qd, self._hi, self._lo)
            np.greater(s, self._hi, out=self.cut)
            np.less(s, self._lo, out=self._mask)
            self.cut |= self._mask
            self.saturated = bool(self.cut.any())
            np.clip(s, self._lo, self._hi, out=s)
        np.copyto(out, s)


def _flexible_model(model, options: ActuationOptions) -> mujoco.MjModel:
    geo = model.geometry
    text = mjcf.mjcf_text(model.profile.name, model.links, geo,
                          geo.thigh + geo.shank + geo.ankle_height,
                          hip_flex=options.hip_flexibility)
    m = mujoco.MjModel.from_xml_string(text)
    m.opt.timestep = model.mj_model.opt.timestep
    return m


def plant_mj_model(model, actuation: ActuationOptions,
                   contact: ContactOptions) -> mujoco.MjModel | None:
    """The plant's own MjModel with the mechanical options applied, or None when none is on.

    Args:
        model: The :class:`sim.model.ExoModel` the plant simulates.
        actuation: Joint friction and hip flexibility (the torque path is per tick).
        contact: Ground friction and softness.
    """
    mechanical = (actuation.coulomb_friction is not None or actuation.viscous_friction
                  is not None or actuation.hip_flexibility is not None or contact.any)
    if not mechanical:
        return None
    if actuation.hip_flexibility is not None:
        m = _flexible_model(model, actuation)
    else:
        m = copy.deepcopy(model.mj_model)
    dofs = np.array([m.jnt_dofadr[m.joint(n).id] for n in model.joint_names])
    fc = per_joint(actuation.coulomb_friction, "coulomb_friction", zero_ok=True)
    if fc is not None:
        m.dof_frictionloss[dofs] = fc
        # MuJoCo's friction constraint is soft: its reference decelerates a sliding joint at
        # 2 v / tc. With the default tc = 20 ms a light joint at 0.5 rad/s needs less than the
        # friction torque and the friction acts like a damper; tc = 2 dt (the shortest
        # MuJoCo recommends) makes it saturate at the friction torque above a few mrad/s.
        m.dof_solref[dofs] = (2.0 * m.opt.timestep, 1.0)
    visc = per_joint(actuation.viscous_friction, "viscous_friction", zero_ok=True)
    if visc is not None:
        m.dof_damping[dofs] = visc
    geoms = [m.geom(g).id for g in (*SOLE_GEOMS, FLOOR_GEOM)]
    if contact.friction is not None:
        m.geom_friction[geoms, 0] = contact.friction
    if contact.stiffness is not None:
        total = float(model.total_mass)
        m.geom_solref[geoms] = contact_solref(contact.stiffness, contact.damping_ratio, total)
    return m
