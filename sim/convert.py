"""The one pair of MuJoCo <-> Pinocchio state conversions for the floating-base model.

Layouts (19 positions, 18 velocities):
    * MuJoCo qpos: pelvis xyz [m], quaternion (w, x, y, z), 12 joints [rad].
    * Pinocchio q: pelvis xyz [m], quaternion (x, y, z, w), 12 joints [rad].
    * MuJoCo qvel: linear velocity in the WORLD frame [m/s], angular velocity in the BODY
      frame [rad/s], 12 joint rates [rad/s].
    * Pinocchio v: linear and angular velocity both in the BODY frame
      (v_lin_body = R^T v_lin_world), 12 joint rates.

Each function takes an optional ``out`` array to fill in place (hot path: no allocation).
"""

from __future__ import annotations

import numpy as np


def _rot_from_wxyz(w: float, x: float, y: float, z: float) -> np.ndarray:
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


def base_rotation_mj(qpos: np.ndarray) -> np.ndarray:
    """(3, 3) pelvis rotation (body to world) from MuJoCo qpos."""
    return _rot_from_wxyz(qpos[3], qpos[4], qpos[5], qpos[6])


def mj_to_pin_q(qpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Pinocchio q from MuJoCo qpos (quaternion wxyz -> xyzw)."""
    q = np.empty(19) if out is None else out
    q[:3] = qpos[:3]
    q[3:6] = qpos[4:7]
    q[6] = qpos[3]
    q[7:] = qpos[7:]
    return q


def pin_to_mj_q(q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """MuJoCo qpos from Pinocchio q (quaternion xyzw -> wxyz)."""
    qpos = np.empty(19) if out is None else out
    qpos[:3] = q[:3]
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    qpos[7:] = q[7:]
    return qpos


def mj_to_pin_v(qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Pinocchio v from MuJoCo (qpos, qvel): world linear velocity -> body frame."""
    v = np.empty(18) if out is None else out
    R = base_rotation_mj(qpos)
    v[:3] = R.T @ qvel[:3]
    v[3:] = qvel[3:]
    return v


def pin_to_mj_v(q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """MuJoCo qvel from Pinocchio (q, v): body linear velocity -> world frame."""
    qvel = np.empty(18) if out is None else out
    R = _rot_from_wxyz(q[6], q[3], q[4], q[5])
    qvel[:3] = R @ v[:3]
    qvel[3:] = v[3:]
    return qvel
