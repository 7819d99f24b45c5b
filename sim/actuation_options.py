"""Actuation and contact realism of the plant: options, their realistic values and sources.

Pure configuration (frozen dataclasses, validated on construction). :class:`sim.plant.Plant`
applies them through :mod:`sim.actuation`; every element is off by default (the ideal plant),
and :meth:`ActuationOptions.realistic` / :meth:`ContactOptions.realistic` hold the values the
realistic plant uses (``PlantOptions(**realistic_mechanics())``). docs/plant.md explains each
value and its source; the docstrings below say it in one line.

Per-joint values are given either once (all joints), per leg joint (6 values in the order of
:data:`sim.device.JOINT_SUFFIXES`: hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll;
both legs get the same) or for all 12 joints (left leg, then right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from core.errors import ConfigError

PerJoint = float | tuple[float, ...]
"""One value, 6 (per leg joint, mirrored) or 12 values."""

# --- realistic values (sources in docs/plant.md, section "Actuation and contact") -----------
TORQUE_TIME_CONSTANT = 0.0075
"""First-order torque-tracking lag [s]: 21 Hz torque bandwidth, the middle of the 5-10 ms the
issue sets for geared electric exoskeleton joints (current loop >1 kHz, the transmission's
compliance and rotor inertia limit the output torque bandwidth to tens of Hz)."""
PEAK_TORQUE = (180.0, 350.0, 219.0, 219.0, 184.0, 82.0)
"""Peak joint torque per leg joint [N m] (hip yaw/transverse, hip roll/frontal, hip
pitch/sagittal, knee, ankle pitch/sagittal, ankle roll/frontal): the limits of an open
Atalante-topology MuJoCo model (project NOTES, 'reference values')."""
RATED_SPEED = 3.0
"""Joint speed up to which the peak torque is available [rad/s] (voltage limit beyond)."""
NO_LOAD_SPEED = 6.0
"""Joint speed at which the motoring torque reaches zero [rad/s]: the model's joint speed
limit (:data:`sim.device.VELOCITY_LIMIT`); the nominal gait needs at most 1.6 rad/s."""
COULOMB_FRICTION = (2.0, 4.0, 4.0, 4.0, 3.0, 2.0)
"""Dry friction per leg joint [N m]: the no-load back-driving friction of a 100:1 strain-wave
gear at the output, 1.5-4 N m (upper end for the large hip/knee/ankle-pitch joints)."""
VISCOUS_FRICTION = 2.0
"""Viscous joint friction [N m s/rad], replacing the ideal model's 1.0 (gear churning and
bearing losses; the ideal plant's value doubled)."""
HIP_FLEX_STIFFNESS = 1.0e5
"""Stiffness of the hip's frontal-plane (roll) flexibility [N m/rad]: the flexible hip joint
of a Wandercraft-origin simulator's exoskeleton+patient example (Jiminy); Atalante's hip
frontal-plane flexibility is documented by Vigne et al., IEEE RA-L 5(1), 2020."""
HIP_FLEX_DAMPING = 100.0
"""Damping of that flexibility [N m s/rad]: a damping ratio of 0.29 for the mode of the
intermediate body on the spring (92 Hz with :data:`HIP_FLEX_INERTIA`). The source's 10 N m s/rad
(ratio 0.03 here) left that mode so lightly damped that with all of the realistic plant
(1 ms encoder latency, 7.5 ms torque lag) the controller drove it unstable within 0.1 s of
standing (measured: 83 Hz hip-roll oscillation, the torque clip reached, a fall at 1.5 s,
with the ideal or the realistic gains); it walks with exact encoders. A bolted structural
compliance with bearings, cable harness and the user's soft tissue around it is damped well
above 0.03; 0.29 is our assumption, not a measurement of a device."""
HIP_FLEX_INERTIA = 0.3
"""Inertia of the small body the flexibility is attached to [kg m^2] (Jiminy's model of a
flexibility: an extra passive joint with a near-zero-inertia body, equivalent to a series
spring-damper as that inertia goes to 0). 0.3 is about 5 % of the leg's inertia about the
hip roll axis; smaller values put the rotor-against-spring mode above 100 Hz, where the
1 kHz controller's explicit damping excites it unless the torque lag filters it (measured on
the default walk without the lag: 0.01 falls at 1.5 s, 0.1 tracks 100x worse, 0.3 walks as
the rigid hip does)."""
GROUND_FRICTION = 0.7
"""Ground Coulomb friction coefficient [-]: rubber sole on dry vinyl/linoleum/concrete,
0.6-0.8 (middle value)."""
GROUND_STIFFNESS = 1.0e6
"""Ground stiffness per contact point [N/m] (Jiminy exoskeleton+patient example): the device
on one sole's 4 corners rings at 25 Hz (160 rad/s)."""
GROUND_DAMPING_RATIO = 1.0
"""Damping ratio of the ground contact [-]. The same source's 2000 N s/m per point is a
damping ratio of 0.16 for the whole device on one sole but 0.5-0.8 for a landing lower leg;
MuJoCo's contact has one mass-normalised ratio for both, and at 0.16 every landing bounced
(restitution 0.6) and the rocking stance sole yawed (the default walk turned 2.7 deg in three
steps, measured). A rubber outsole's impact is close to plastic: critically damped."""
CONTACT_POINTS = 4
"""Contact points a flat sole rests on (the box corners MuJoCo's box-plane collision makes)."""


def per_joint(value: PerJoint | None, name: str, zero_ok: bool = False) -> np.ndarray | None:
    """(12,) per-joint array from one, 6 (mirrored) or 12 values; None stays None.

    Raises:
        ConfigError: wrong count, non-finite, negative, or zero unless ``zero_ok`` (names
            ``name``).
    """
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    bad = arr < 0.0 if zero_ok else arr <= 0.0
    if arr.ndim != 1 or arr.size not in (1, 6, 12) or not np.all(np.isfinite(arr)) or np.any(
            bad):
        sign = ">= 0" if zero_ok else "> 0"
        raise ConfigError(f"{name} must be 1, 6 (per leg joint) or 12 finite values {sign},"
                          f" got {value!r}", field=name)
    if arr.size == 1:
        return np.full(12, arr[0])
    return np.tile(arr, 2) if arr.size == 6 else arr.copy()


@dataclass(frozen=True)
class HipFlexibility:
    """A series spring-damper in the hip's frontal plane (a passive hinge before hip roll)."""

    stiffness: float = HIP_FLEX_STIFFNESS
    """Rotational stiffness [N m/rad]."""
    damping: float = HIP_FLEX_DAMPING
    """Rotational damping [N m s/rad]."""
    inertia: float = HIP_FLEX_INERTIA
    """Inertia of the intermediate body (the passive joint's armature) [kg m^2]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"hip flexibility {f.name} must be finite and > 0, got {v!r}",
                                  field=f"hip_flexibility.{f.name}")


@dataclass(frozen=True)
class ActuationOptions:
    """How joint torques reach the joints; every element off by default (ideal actuators)."""

    torque_time_constant: float = 0.0
    """First-order lag of the delivered torque behind the command [s]; 0 = off."""
    peak_torque: PerJoint | None = None
    """Peak torque per joint [N m]; with :attr:`rated_speed` and :attr:`no_load_speed` the
    torque-speed envelope; None = off."""
    rated_speed: PerJoint = RATED_SPEED
    """Speed up to which the peak torque is available [rad/s]."""
    no_load_speed: PerJoint = NO_LOAD_SPEED
    """Speed at which the motoring torque falls to zero (linear from the rated speed)
    [rad/s]; braking torque (tau * qd < 0) stays at the peak."""
    coulomb_friction: PerJoint | None = None
    """Dry (Coulomb) joint friction, opposing motion, sticking below it [N m]; None = off."""
    viscous_friction: PerJoint | None = None
    """Viscous joint friction [N m s/rad], replacing the model's joint damping; None = the
    model's (:data:`sim.device.DAMPING`)."""
    hip_flexibility: HipFlexibility | None = None
    """A series spring-damper in each hip's frontal plane; None = rigid hips."""

    def __post_init__(self) -> None:
        tc = self.torque_time_constant
        if not (math.isfinite(tc) and 0.0 <= tc <= 0.1):
            raise ConfigError(f"torque_time_constant {tc!r} s is outside 0-0.1 s",
                              field="torque_time_constant")
        per_joint(self.peak_torque, "peak_torque")
        rated = per_joint(self.rated_speed, "rated_speed")
        top = per_joint(self.no_load_speed, "no_load_speed")
        if np.any(top <= rated):
            raise ConfigError("no_load_speed must exceed rated_speed on every joint",
                              field="no_load_speed")
        per_joint(self.coulomb_friction, "coulomb_friction", zero_ok=True)
        per_joint(self.viscous_friction, "viscous_friction", zero_ok=True)

    @property
    def any(self) -> bool:
        """Whether any element is on."""
        return (self.torque_time_constant > 0.0 or self.peak_torque is not None
                or self.coulomb_friction is not None or self.viscous_friction is not None
                or self.hip_flexibility is not None)

    @classmethod
    def realistic(cls) -> ActuationOptions:
        """The realistic plant's actuation (values and sources: module constants)."""
        return cls(
            torque_time_constant=TORQUE_TIME_CONSTANT,
            peak_torque=PEAK_TORQUE,
            rated_speed=RATED_SPEED,
            no_load_speed=NO_LOAD_SPEED,
            coulomb_friction=COULOMB_FRICTION,
            viscous_friction=VISCOUS_FRICTION,
            hip_flexibility=HipFlexibility(),
        )


@dataclass(frozen=True)
class ContactOptions:
    """Ground contact between soles and floor; None fields keep the model's values."""

    friction: float | None = None
    """Coulomb friction coefficient [-]; None = the model's (1.0)."""
    stiffness: float | None = None
    """Ground stiffness per contact point [N/m]; it replaces the model's solref by the
    (timeconst, dampratio) of that spring carrying the whole device on one sole's
    :data:`CONTACT_POINTS` points with :attr:`damping_ratio`
    (:func:`sim.actuation.contact_solref`); None = the model's solref."""
    damping_ratio: float = GROUND_DAMPING_RATIO
    """Damping ratio of that contact [-] (used with :attr:`stiffness`)."""

    def __post_init__(self) -> None:
        mu = self.friction
        if mu is not None and not (math.isfinite(mu) and 0.05 <= mu <= 2.0):
            raise ConfigError(f"ground friction {mu!r} is outside 0.05-2", field="friction")
        k = self.stiffness
        if k is not None and not (math.isfinite(k) and 1e3 <= k <= 1e9):
            raise ConfigError(f"ground stiffness {k!r} N/m is outside 1e3-1e9 N/m",
                              field="stiffness")
        z = self.damping_ratio
        if not (math.isfinite(z) and 0.05 <= z <= 5.0):
            raise ConfigError(f"ground damping_ratio {z!r} is outside 0.05-5",
                              field="damping_ratio")

    @property
    def any(self) -> bool:
        """Whether any element differs from the model."""
        return self.friction is not None or self.stiffness is not None

    @classmethod
    def realistic(cls) -> ContactOptions:
        """The realistic plant's contact (values and sources: module constants)."""
        return cls(friction=GROUND_FRICTION, stiffness=GROUND_STIFFNESS,
                   damping_ratio=GROUND_DAMPING_RATIO)


def realistic_mechanics() -> dict[str, ActuationOptions | ContactOptions]:
    """``PlantOptions`` keyword arguments of the realistic actuation and contact:
    ``PlantOptions(**realistic_mechanics(), noise=..., ...)``."""
    return {"actuation": ActuationOptions.realistic(), "contact": ContactOptions.realistic()}
