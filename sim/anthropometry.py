"""Winter's anthropometric tables and the rigid-body arithmetic that combines segments.

Pure math, no I/O. Sources: Winter, *Biomechanics and Motor Control of Human Movement*
(2009), Table 4.1 (mass fraction, CoM position as a fraction of the segment length from the
proximal end, radius of gyration about the CoM as a fraction of the segment length) and the
joint heights as fractions of the body height H. Winter gives no long-axis radius of gyration;
de Leva's (1996) male values are used for thigh, shank and foot, and de Leva's trunk value for
the head-arms-trunk (HAT) segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# --- Winter Table 4.1: mass fraction of body mass [-] -------------------------------------
MASS_FOOT = 0.0145
MASS_SHANK = 0.0465
MASS_THIGH = 0.100
MASS_HAT = 0.678

# CoM from the proximal end, fraction of segment length [-]
COM_FOOT = 0.50
COM_SHANK = 0.433
COM_THIGH = 0.433
COM_HAT = 0.626  # from the greater trochanter (hip) towards the glenohumeral joint

# Radius of gyration about the CoM, transverse axes, fraction of segment length [-]
GYR_FOOT = 0.475
GYR_SHANK = 0.302
GYR_THIGH = 0.323
GYR_HAT = 0.496

# Radius of gyration about the long axis (de Leva 1996, male) [-]
GYR_LONG_FOOT = 0.124
GYR_LONG_SHANK = 0.103
GYR_LONG_THIGH = 0.149
GYR_LONG_HAT = 0.191

# --- Joint heights and lengths as fractions of body height H [-] --------------------------
HIP_HEIGHT = 0.530
KNEE_HEIGHT = 0.285
ANKLE_HEIGHT = 0.039
SHOULDER_HEIGHT = 0.818
THIGH_LENGTH = HIP_HEIGHT - KNEE_HEIGHT  # 0.245 H
SHANK_LENGTH = KNEE_HEIGHT - ANKLE_HEIGHT  # 0.246 H
FOOT_LENGTH = 0.152
FOOT_WIDTH = 0.055


@dataclass(frozen=True)
class RigidBody:
    """Mass properties of one rigid body, expressed in some body frame."""

    mass: float
    """Mass [kg]."""
    com: np.ndarray
    """(3,) centre of mass in the body frame [m]."""
    inertia: np.ndarray
    """(3, 3) rotational inertia about the CoM, body-frame axes [kg m^2]."""


def box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    """Inertia of a solid box about its centre.

    Args:
        mass: Mass [kg].
        size: Full edge lengths (x, y, z) [m].

    Returns:
        (3, 3) diagonal inertia [kg m^2].
    """
    x, y, z = size
    return np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * (mass / 12.0)


def segment_inertia(mass: float, length: float, gyr: float, gyr_long: float) -> np.ndarray:
    """Inertia of a limb segment whose long axis is the body z axis.

    Args:
        mass: Segment mass [kg].
        length: Segment length [m].
        gyr: Transverse radius of gyration (x and y) as a fraction of ``length`` [-].
        gyr_long: Long-axis (z) radius of gyration as a fraction of ``length`` [-].

    Returns:
        (3, 3) diagonal inertia about the segment CoM [kg m^2].
    """
    rt = gyr * length
    rl = gyr_long * length
    return np.diag([rt * rt, rt * rt, rl * rl]) * mass


def sphere_inertia(mass: float, radius: float) -> np.ndarray:
    """Inertia of a solid sphere about its centre [kg m^2]."""
    return np.eye(3) * (0.4 * mass * radius * radius)


def combine(parts: list[RigidBody]) -> RigidBody:
    """Combines rigid bodies sharing one frame into one (parallel-axis theorem).

    Args:
        parts: Bodies expressed in the same frame; zero-mass parts are ignored.

    Returns:
        The combined body: total mass, mass-weighted CoM and inertia about that CoM.
    """
    parts = [p for p in parts if p.mass > 0.0]
    mass = float(sum(p.mass for p in parts))
    if mass <= 0.0:
        return RigidBody(0.0, np.zeros(3), np.zeros((3, 3)))
    com = sum(p.mass * np.asarray(p.com, float) for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = np.asarray(p.com, float) - com
        inertia += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return RigidBody(mass, com, 0.5 * (inertia + inertia.T))
