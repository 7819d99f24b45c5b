"""The parametric Atalante-like exoskeleton with its user: links, joints and mass properties.

Pure math, no I/O: :func:`build_links` turns a profile (and optionally a randomization) into
link specifications that :mod:`sim.mjcf` writes out as the one MJCF file.

Kinematic tree (body frames sit on the joint axes; x forward, y left, z up at zero pose)::

    pelvis (free joint; origin at the midpoint of the two hip centres)
      torso            welded to the pelvis; the user's HAT and the device's back frame
      hip_yaw_l        hinge z    at (0, +hip_spacing/2, 0)
        hip_roll_l     hinge x
          thigh_l      hinge y    (hip pitch)
            shank_l    hinge y    at (0, 0, -thigh_length)   (knee)
              ankle_l  hinge y    at (0, 0, -shank_length)   (ankle pitch)
                foot_l hinge x                               (ankle roll), sole box below
      hip_yaw_r ...    mirrored

Sign conventions: hip pitch < 0 is flexion (thigh forward), knee > 0 is flexion, ankle
pitch < 0 tilts the toes up relative to the shank; hip roll > 0 moves the left foot outward
(+y) and the right foot inward.

Device mass split (82 kg, our choice; Atalante's is not public), per link [kg]:
pelvis 16 (hip structure), torso 8 (back frame, battery), and per leg hip_yaw 2.5,
hip_roll 3.5, thigh 9, shank 7, ankle 1.5, foot 5.5 (29 per leg). The device's pelvis and
back sit behind the user (``BACK_OFFSET``); that offset was calibrated once so that the
default profile's standing CoM x, relative to the midpoint of the sole centres, lands in the
middle of the paper's [-0.122, -0.106] m. The user's segments (Winter) ride on the same links:
HAT on the torso, thigh/shank/foot on the device's thigh/shank/foot. Each link carries ONE
inertia combining its device part, the user's segment and any payload (parallel axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim import anthropometry as anth
from sim.anthropometry import RigidBody
from sim.profile import UserProfile
from sim.randomize import ModelRandomization, perturb

DEVICE_MASS = {
    "pelvis": 16.0,
    "torso": 8.0,
    "hip_yaw": 2.5,
    "hip_roll": 3.5,
    "thigh": 9.0,
    "shank": 7.0,
    "ankle": 1.5,
    "foot": 5.5,
}
"""Device mass per link [kg]; legs listed once (per leg). Sum over the tree: 82 kg."""

HIP_SPACING = 0.22
"""Distance between the two hip joint centres [m]."""
SOLE_SIZE = (0.30, 0.14, 0.02)
"""Sole box: length, width, thickness [m]."""
SOLE_FORWARD = 0.10
"""How far the sole centre lies ahead of the ankle axis [m]."""
ANKLE_PLATE = 0.03
"""Ankle axis height above the sole bottom beyond the user's ankle height [m]."""
BACK_OFFSET = -0.18
"""Fore-aft position of the device's pelvis and back-frame CoM behind the hips [m]."""
DEVICE_LATERAL = 0.05
"""Device thigh/shank structure CoM outboard of the leg axis [m]."""

JOINT_SUFFIXES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
"""Per-leg joint order (left leg first, then right)."""

HIP_EXTENSION_LIMIT = 0.05
"""Hip pitch extension stop [rad]. In flat-footed walking the trailing leg's hip extends
with the step length; this stop makes steps beyond about 0.2 m kinematically infeasible for
the default user (0.17 m for a 1.50 m user, 0.22 m for a 1.90 m one), as on the paper's
device ("the largest kinematically feasible step length ... is less than 0.2 m"), while
0.15 m steps keep at least 0.04 rad to the stop for every user in the range."""

# (lower, upper) for the LEFT leg [rad]; the right leg mirrors yaw and roll.
_LIMITS_LEFT = {
    "hip_yaw": (-0.5, 0.5),
    "hip_roll": (-0.35, 0.5),
    "hip_pitch": (-1.6, HIP_EXTENSION_LIMIT),
    "knee": (0.0, 2.0),
    "ankle_pitch": (-0.7, 0.5),
    "ankle_roll": (-0.35, 0.35),
}
TORQUE_LIMIT = {
    "hip_yaw": 200.0,
    "hip_roll": 400.0,
    "hip_pitch": 400.0,
    "knee": 400.0,
    "ankle_pitch": 400.0,
    "ankle_roll": 300.0,
}
"""Actuator torque limit per joint [N m]."""
VELOCITY_LIMIT = 6.0
"""Joint speed limit, all joints [rad/s]."""
ARMATURE = 0.1
"""Reflected rotor inertia on each joint [kg m^2]."""
DAMPING = 1.0
"""Viscous joint damping [N m s/rad]."""


@dataclass(frozen=True)
class Link:
    """One body of the tree and the joint that connects it to its parent."""

    name: str
    """Body name [-]."""
    parent: str
    """Parent body name ("world" for the pelvis) [-]."""
    pos: tuple[float, float, float]
    """Body origin in the parent frame at zero pose [m]."""
    joint: str | None
    """Hinge name, or None when welded (torso) or free (pelvis) [-]."""
    axis: tuple[float, float, float]
    """Hinge axis in the body frame [-]."""
    limits: tuple[float, float]
    """Joint range (lower, upper) [rad]."""
    inertial: RigidBody
    """Combined mass properties of device part, user segment and payloads (body frame)."""
    segment: float = 0.0
    """Length of the visual link towards its child (thigh, shank), 0 if none [m]."""


@dataclass(frozen=True)
class DeviceGeometry:
    """Lengths that follow from the profile (the device's adjustable settings)."""

    thigh: float
    """Hip to knee axis [m]."""
    shank: float
    """Knee to ankle axis [m]."""
    ankle_height: float
    """Ankle axis above the sole bottom [m]."""
    hip_spacing: float = HIP_SPACING
    """Distance between the hip centres [m]."""


def geometry(profile: UserProfile) -> DeviceGeometry:
    """The device's link lengths for a profile."""
    return DeviceGeometry(
        thigh=profile.thigh_length,
        shank=profile.shank_length,
        ankle_height=anth.ANKLE_HEIGHT * profile.height + ANKLE_PLATE,
    )


def _device_parts(geo: DeviceGeometry, side: float) -> dict[str, RigidBody]:
    """Device mass properties per link, in link frames; ``side`` is +1 left, -1 right."""
    m = DEVICE_MASS
    lat = side * DEVICE_LATERAL
    sx, sy, _ = SOLE_SIZE
    return {
        "hip_yaw": RigidBody(m["hip_yaw"], np.array([-0.03, 0.0, 0.04]),
                             anth.box_inertia(m["hip_yaw"], (0.12, 0.10, 0.10))),
        "hip_roll": RigidBody(m["hip_roll"], np.array([0.0, 0.0, -0.03]),
                              anth.box_inertia(m["hip_roll"], (0.12, 0.12, 0.12))),
        "thigh": RigidBody(m["thigh"], np.array([0.0, lat, -0.45 * geo.thigh]),
                           anth.box_inertia(m["thigh"], (0.10, 0.08, geo.thigh))),
        "shank": RigidBody(m["shank"], np.array([0.0, lat, -0.45 * geo.shank]),
                           anth.box_inertia(m["shank"], (0.09, 0.07, geo.shank))),
        "ankle": RigidBody(m["ankle"], np.zeros(3), anth.box_inertia(m["ankle"], (0.08,) * 3)),
        "foot": RigidBody(m["foot"], np.array([0.8 * SOLE_FORWARD, 0.0, 0.03 - geo.ankle_height]),
                          anth.box_inertia(m["foot"], (sx, sy, 0.05))),
    }


def _user_segments(profile: UserProfile, geo: DeviceGeometry) -> dict[str, RigidBody]:
    """The user's Winter segments in the frames of the links they ride on."""
    M, H = profile.mass, profile.height
    hat_len = (anth.SHOULDER_HEIGHT - anth.HIP_HEIGHT) * H
    foot_len = anth.FOOT_LENGTH * H
    foot_seg = 0.75 * foot_len  # ankle to the metatarsal heads
    m_foot = anth.MASS_FOOT * M
    rt, rl = anth.GYR_FOOT * foot_seg, anth.GYR_LONG_FOOT * foot_seg
    return {
        "hat": RigidBody(anth.MASS_HAT * M, np.array([0.0, 0.0, anth.COM_HAT * hat_len]),
                         anth.segment_inertia(anth.MASS_HAT * M, hat_len, anth.GYR_HAT,
                                              anth.GYR_LONG_HAT)),
        "thigh": RigidBody(anth.MASS_THIGH * M, np.array([0.0, 0.0, -anth.COM_THIGH * geo.thigh]),
                           anth.segment_inertia(anth.MASS_THIGH * M, geo.thigh, anth.GYR_THIGH,
                                                anth.GYR_LONG_THIGH)),
        "shank": RigidBody(anth.MASS_SHANK * M, np.array([0.0, 0.0, -anth.COM_SHANK * geo.shank]),
                           anth.segment_inertia(anth.MASS_SHANK * M, geo.shank, anth.GYR_SHANK,
                                                anth.GYR_LONG_SHANK)),
        # foot: heel 0.25 foot length behind the ankle, CoM at half the foot length
        "foot": RigidBody(m_foot, np.array([0.25 * foot_len, 0.0,
                                            -0.5 * anth.ANKLE_HEIGHT * H]),
                          np.diag([rl * rl, rt * rt, rt * rt]) * m_foot),
    }


def _payload_parts(profile: UserProfile) -> dict[str, list[RigidBody]]:
    out: dict[str, list[RigidBody]] = {}
    for p in profile.payloads:
        out.setdefault(p.body, []).append(
            RigidBody(p.mass, np.array(p.offset, float), anth.sphere_inertia(p.mass, p.radius))
        )
    return out


def build_links(
    profile: UserProfile, randomization: ModelRandomization | None = None
) -> tuple[Link, ...]:
    """The link specifications of the device with its user, parents before children.

    Args:
        profile: The user and device settings.
        randomization: Perturbs the user's segments (CoM, inertia); None for the nominal model.

    Returns:
        Links in tree order: pelvis, torso, left leg (6), right leg (6).
    """
    geo = geometry(profile)
    user = _user_segments(profile, geo) if profile.has_user else {}
    pert = randomization.perturbations() if randomization is not None else {}
    loads = _payload_parts(profile)

    def user_part(seg: str, key: str) -> list[RigidBody]:
        if seg not in user:
            return []
        body = user[seg]
        if key in pert:
            body = perturb(body, *pert[key])
        return [body]

    pelvis_dev = RigidBody(DEVICE_MASS["pelvis"], np.array([BACK_OFFSET, 0.0, 0.05]),
                           anth.box_inertia(DEVICE_MASS["pelvis"], (0.20, 0.40, 0.20)))
    torso_dev = RigidBody(DEVICE_MASS["torso"], np.array([BACK_OFFSET - 0.05, 0.0, 0.25]),
                          anth.box_inertia(DEVICE_MASS["torso"], (0.10, 0.35, 0.40)))
    links = [
        Link("pelvis", "world", (0.0, 0.0, 0.0), None, (0, 0, 0), (0.0, 0.0),
             anth.combine([pelvis_dev, *loads.get("pelvis", [])])),
        Link("torso", "pelvis", (0.0, 0.0, 0.0), None, (0, 0, 0), (0.0, 0.0),
             anth.combine([torso_dev, *user_part("hat", "hat"), *loads.get("torso", [])])),
    ]
    for s, side in (("l", 1.0), ("r", -1.0)):
        dev = _device_parts(geo, side)
        axes = {"hip_yaw": (0, 0, 1), "hip_roll": (1, 0, 0), "hip_pitch": (0, 1, 0),
                "knee": (0, 1, 0), "ankle_pitch": (0, 1, 0), "ankle_roll": (1, 0, 0)}
        chain = (  # body, device key, user segment, joint, pos, visual segment
            (f"hip_yaw_{s}", "hip_yaw", None, "hip_yaw", (0.0, side * geo.hip_spacing / 2, 0.0), 0),
            (f"hip_roll_{s}", "hip_roll", None, "hip_roll", (0.0, 0.0, 0.0), 0.0),
            (f"thigh_{s}", "thigh", "thigh", "hip_pitch", (0.0, 0.0, 0.0), geo.thigh),
            (f"shank_{s}", "shank", "shank", "knee", (0.0, 0.0, -geo.thigh), geo.shank),
            (f"ankle_{s}", "ankle", None, "ankle_pitch", (0.0, 0.0, -geo.shank), 0.0),
            (f"foot_{s}", "foot", "foot", "ankle_roll", (0.0, 0.0, 0.0), 0.0),
        )
        parent = "pelvis"
        for body, dkey, useg, jkey, pos, seg in chain:
            lo, hi = _LIMITS_LEFT[jkey]
            if side < 0 and jkey in ("hip_yaw", "hip_roll", "ankle_roll"):
                lo, hi = -hi, -lo
            parts = [dev[dkey], *(user_part(useg, body) if useg else []), *loads.get(body, [])]
            links.append(Link(body, parent, pos, f"{s}_{jkey}", axes[jkey], (lo, hi),
                              anth.combine(parts), float(seg)))
            parent = body
    return tuple(links)


def joint_names() -> tuple[str, ...]:
    """The 12 actuated joints in controller order (left leg, then right)."""
    return tuple(f"{s}_{j}" for s in ("l", "r") for j in JOINT_SUFFIXES)


def torque_limits() -> np.ndarray:
    """(12,) actuator torque limits in joint order [N m]."""
    return np.array([TORQUE_LIMIT[j] for _ in ("l", "r") for j in JOINT_SUFFIXES])
