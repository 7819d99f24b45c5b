"""Builds the exoskeleton+user model once and loads it into both MuJoCo and Pinocchio.

:func:`build_model` generates the MJCF text (:mod:`sim.mjcf`), writes it atomically to a
content-addressed file in a cache folder, and loads that same file with
``mujoco.MjModel.from_xml_path`` and ``pin.buildModelFromMJCF``: one description, two
consumers, so mass, CoM and mass matrix agree to round-off.

Frames and conventions:
    * World: x forward, y left, z up; the floor is z = 0.
    * Pinocchio configuration q (19): pelvis xyz [m], quaternion (x, y, z, w), 12 joints in
      :attr:`ExoModel.joint_names` order. MuJoCo's qpos stores the quaternion as (w, x, y, z);
      use :mod:`sim.convert`.
    * Sole sites ``l_sole``/``r_sole`` sit at the centre of each sole's bottom face, i.e. on the
      ground when the foot is flat; "foot position" everywhere means this point.
    * Standing CoM x (:func:`standing_com_offset`) is measured in the world frame relative to
      the midpoint of the two sole centres in :attr:`ExoModel.q_stand`, the frame in which the
      paper's [-0.122, -0.106] m range is reproduced.
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from core.errors import ModelError
from sim import device, mjcf
from sim.atomic import write_text_atomic
from sim.profile import UserProfile
from sim.randomize import ModelRandomization

STAND_KNEE = 0.30
"""Knee flexion of the nominal standing pose [rad] (hip -0.15, ankle -0.15 keep feet flat)."""
SOLE_SITES = ("l_sole", "r_sole")


@dataclass(frozen=True)
class ExoModel:
    """The exoskeleton with its user, loaded in MuJoCo and Pinocchio from one MJCF file."""

    profile: UserProfile
    """The user profile it was built from."""
    randomization: ModelRandomization | None
    """The user-segment perturbation, or None for the nominal model."""
    mjcf_path: Path
    """The generated MJCF file both simulators loaded."""
    mj_model: mujoco.MjModel
    """MuJoCo model (physics)."""
    pin_model: pin.Model
    """Pinocchio model (free-flyer root + 12 hinges) with limits set."""
    links: tuple[device.Link, ...]
    """Link specifications (mass properties per body)."""
    geometry: device.DeviceGeometry
    """Link lengths and ankle height [m]."""
    joint_names: tuple[str, ...]
    """The 12 actuated joints: left hip yaw, roll, pitch, knee, ankle pitch, roll; then right."""
    q_stand: np.ndarray
    """(19,) Pinocchio configuration of the nominal standing pose, soles flat on z = 0 and
    the sole-centre midpoint at the world origin."""
    lower_limits: np.ndarray
    """(12,) joint lower limits [rad]."""
    upper_limits: np.ndarray
    """(12,) joint upper limits [rad]."""
    velocity_limits: np.ndarray
    """(12,) joint speed limits [rad/s]."""
    torque_limits: np.ndarray
    """(12,) actuator torque limits [N m]."""
    total_mass: float
    """Device + user + payload mass [kg]."""
    sole_sites: tuple[str, str] = SOLE_SITES
    """Site (MuJoCo) / frame (Pinocchio) names at the sole centres, left then right."""
    sole_size: tuple[float, float] = (device.SOLE_SIZE[0], device.SOLE_SIZE[1])
    """Sole length (x) and width (y) [m]."""
    sole_forward: float = device.SOLE_FORWARD
    """Sole centre ahead of the ankle axis [m]."""
    pelvis_body: str = "pelvis"
    """Floating-base body name."""
    torso_body: str = "torso"
    """Body carrying the user's HAT; pushes act on it."""

    @property
    def q_stand_joints(self) -> np.ndarray:
        """(12,) joint part of :attr:`q_stand` [rad]."""
        return self.q_stand[7:].copy()

    @property
    def weight(self) -> float:
        """Total weight [N]."""
        return self.total_mass * 9.81


def _write_atomic(path: Path, text: str) -> None:
    write_text_atomic(path, text)

def default_cache_dir() -> Path:
    """Where generated MJCF files go unless told otherwise."""
    return Path(tempfile.gettempdir()) / "exo_ddpc_models"


def _stand_joints() -> np.ndarray:
    a = STAND_KNEE / 2
    leg = [0.0, 0.0, -a, STAND_KNEE, -a, 0.0]
    return np.array(leg + leg)


def _standing_q(pin_model: pin.Model) -> np.ndarray:
    """Places the pelvis so that both soles lie flat on z = 0, centred on the origin."""
    q = pin.neutral(pin_model)
    q[7:] = _stand_joints()
    data = pin_model.createData()
    pin.framesForwardKinematics(pin_model, data, q)
    mid = sum(data.oMf[pin_model.getFrameId(s)].translation for s in SOLE_SITES) / 2
    q[:3] -= mid
    return q


def build_model(
    profile: UserProfile,
    randomization: ModelRandomization | None = None,
    cache_dir: str | Path | None = None,
) -> ExoModel:
    """Builds the model for a profile (optionally randomized).

    Args:
        profile: The user and device settings.
        randomization: Perturbation of the user's segments, None for the nominal model.
        cache_dir: Folder for the generated MJCF (default :func:`default_cache_dir`); files
            are named by a hash of their content, so equal models share one file.

    Returns:
        The loaded model.

    Raises:
        ModelError: The MJCF could not be written or loaded, or the two loaders disagree on
            the joint layout.
    """
    links = device.build_links(profile, randomization)
    geo = device.geometry(profile)
    z0 = geo.thigh + geo.shank + geo.ankle_height
    text = mjcf.mjcf_text(profile.name, links, geo, z0)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    path = folder / f"exo_{profile.name}_{digest}.xml"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text() != text:  # rewrite a damaged cache entry
            _write_atomic(path, text)
        mj_model = mujoco.MjModel.from_xml_path(str(path))
        pin_model = pin.buildModelFromMJCF(str(path))
    except (OSError, ValueError, RuntimeError) as exc:
        raise ModelError(f"cannot build the model for profile '{profile.name}': {exc}",
                         path=str(path)) from exc
    names = device.joint_names()
    mj_names = tuple(mj_model.joint(i).name for i in range(1, mj_model.njnt))
    pin_names = tuple(pin_model.names[2:])
    if mj_names != names or pin_names != names or pin_model.nq != 19:
        raise ModelError("joint layout differs between MuJoCo and Pinocchio",
                         mujoco=mj_names, pinocchio=pin_names)
    lower = np.array([lk.limits[0] for lk in links if lk.joint])
    upper = np.array([lk.limits[1] for lk in links if lk.joint])
    tau_max = device.torque_limits()
    vel_max = np.full(12, device.VELOCITY_LIMIT)
    pin_model.lowerPositionLimit[7:] = lower
    pin_model.upperPositionLimit[7:] = upper
    pin_model.lowerPositionLimit[:7] = -10.0
    pin_model.upperPositionLimit[:7] = 10.0
    pin_model.velocityLimit[6:] = vel_max
    pin_model.effortLimit[6:] = tau_max
    return ExoModel(
        profile=profile,
        randomization=randomization,
        mjcf_path=path,
        mj_model=mj_model,
        pin_model=pin_model,
        links=links,
        geometry=geo,
        joint_names=names,
        q_stand=_standing_q(pin_model),
        lower_limits=lower,
        upper_limits=upper,
        velocity_limits=vel_max,
        torque_limits=tau_max,
        total_mass=float(sum(lk.inertial.mass for lk in links)),
    )


def standing_com(model: ExoModel, q: np.ndarray | None = None) -> np.ndarray:
    """(3,) whole-body CoM [m] in the world frame at ``q`` (default :attr:`ExoModel.q_stand`)."""
    data = model.pin_model.createData()
    return pin.centerOfMass(model.pin_model, data, model.q_stand if q is None else q).copy()


def standing_com_offset(
    profile: UserProfile,
    randomization: ModelRandomization | None = None,
    cache_dir: str | Path | None = None,
) -> np.ndarray:
    """(3,) standing CoM relative to the midpoint of the sole centres [m] (world axes)."""
    model = build_model(profile, randomization, cache_dir)
    return standing_com(model)  # q_stand puts the sole midpoint at the origin
