"""What the plant reports every tick, in the controller's (Pinocchio) conventions.

A :class:`Measurement` is preallocated once and refreshed in place; its arrays keep their
identity across ticks, so a controller may hold references to them.

Conventions (see :mod:`core.types`): "relative to a foot" is the world-frame difference
``p - p_foot`` where ``p_foot`` is the sole centre (the ``l_sole``/``r_sole`` site on the
bottom face). ``eta`` = CoM rel. left sole (xyz), rel. right sole (xyz); ``mu`` = total CoP
rel. left sole (xy), rel. right sole (xy).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass
class Measurement:
    """One tick of plant measurements (refreshed in place; not frozen on purpose)."""

    t: float = 0.0
    """Device time [s]."""
    q: np.ndarray = field(default_factory=lambda: np.zeros(19))
    """(19,) configuration: pelvis xyz [m], quaternion (x, y, z, w), joints [rad]."""
    v: np.ndarray = field(default_factory=lambda: np.zeros(18))
    """(18,) velocity: pelvis linear and angular in the pelvis frame [m/s, rad/s], joints
    [rad/s]."""
    joint_tau: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """(12,) torques applied in the last step, after clipping [N m]."""
    sole_normal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) vertical contact force on the left and right sole [N]."""
    sole_force: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    """(2, 3) total contact force on each sole, world frame [N]."""
    sole_cop: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    """(2, 2) each sole's own CoP, world xy [m] (its centre when unloaded)."""
    sole_cop_rel: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    """(2, 2) each sole's own CoP relative to that sole's centre [m]."""
    cop: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) CoP of both soles together, world xy [m] (CoM ground projection in flight)."""
    mu: np.ndarray = field(default_factory=lambda: np.zeros(4))
    """(4,) total CoP relative to the left sole (xy), then the right sole (xy) [m]."""
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) whole-body CoM, world frame [m]."""
    eta: np.ndarray = field(default_factory=lambda: np.zeros(6))
    """(6,) CoM relative to the left sole (xyz), then the right sole (xyz) [m]."""
    sole_pos: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    """(2, 3) sole centres (bottom face), world frame [m]."""
    sole_rot: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (2, 1, 1)))
    """(2, 3, 3) sole orientations (sole to world) [-]."""
    push: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) external force applied on the torso in the last step, world frame [N]."""

    def __post_init__(self) -> None:
        self._bind_views()

    def __getstate__(self) -> dict:
        # Copies and pickles carry the fields only; the views are rebound to the new arrays.
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def _bind_views(self) -> None:
        # Views used by the 1 kHz refresh (the arrays keep their identity, so they stay valid).
        self.sole_rot9 = self.sole_rot.reshape(2, 9)
        """(2, 9) view of ``sole_rot``, one row-major rotation per sole."""
        self.v_lin = self.v[:3]
        """(3,) view of ``v``: pelvis linear velocity (pelvis frame) [m/s]."""
        self.v_rest = self.v[3:]
        """(15,) view of ``v``: pelvis angular velocity, then joint velocities."""
        self.com_xy = self.com[:2]
        """(2,) view of ``com``: its ground projection [m]."""
        self._eta2 = self.eta.reshape(2, 3)
        self._mu2 = self.mu.reshape(2, 2)
        self._sole_xy = self.sole_pos[:, :2]

    @property
    def joint_q(self) -> np.ndarray:
        """(12,) joint positions [rad] (a view into ``q``)."""
        return self.q[7:]

    @property
    def joint_qd(self) -> np.ndarray:
        """(12,) joint velocities [rad/s] (a view into ``v``)."""
        return self.v[6:]

    @property
    def in_contact(self) -> bool:
        """Whether any sole carries load."""
        return bool(self.sole_normal.sum() > 1.0)

    def copy_into(self, dst: Measurement) -> None:
        """Copies every field into ``dst`` without allocating."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                np.copyto(getattr(dst, f.name), value)
            else:
                setattr(dst, f.name, value)

    def refresh_relative(self) -> None:
        """Recomputes ``eta``, ``mu`` and ``sole_cop_rel`` from the absolute fields."""
        np.subtract(self.com, self.sole_pos, out=self._eta2)
        np.subtract(self.cop, self._sole_xy, out=self._mu2)
        np.subtract(self.sole_cop, self._sole_xy, out=self.sole_cop_rel)
