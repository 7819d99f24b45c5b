"""Sole contact forces and centres of pressure read from MuJoCo in one C call.

``mj_rnePostConstraint`` sums every contact force acting on a body into ``cfrc_ext`` (a
world-aligned wrench [torque, force] about the subtree CoM of the body's root), in C. For a
foot body that carries no applied perturbation (pushes act on the torso only), this is the
net ground reaction on its sole. The CoP of the sole is the point on the ground plane
z = ``ground_z`` where that wrench has no horizontal moment, which equals the paper's
force-weighted mean of the contact points, ``p_cop = sum_i f_i^z p_i / sum_i f_i^z``
(eq. 2), for contacts on the plane. This replaced a numpy pass over ``d.contact``, itself
written to avoid a Python loop over ``mj_contactForce`` (NOTES: 15 % of a 1 kHz tick); the
benchmark ``ddpc bench sim`` times all three against each other.
"""

from __future__ import annotations

import mujoco
import numpy as np

from core.errors import ConfigError

MIN_FORCE = 1.0
"""Below this normal force [N] a sole counts as unloaded; its CoP is reported at its centre."""


class SoleContacts:
    """Reads per-sole ground reactions and CoPs from an ``MjData`` in place.

    Args:
        mj_model: The model.
        sole_geoms: Names of the left and right sole geoms.
        ground_z: Height of the floor plane [m].
        sole_sites: Names of the left and right sole-centre sites; with them :meth:`read`
            needs no ``sole_xy`` (it looks up the centre of an unloaded sole itself).
    """

    def __init__(self, mj_model: mujoco.MjModel, sole_geoms: tuple[str, str],
                 ground_z: float = 0.0, sole_sites: tuple[str, str] | None = None) -> None:
        self._m = mj_model
        self._sites = None if sole_sites is None else tuple(mj_model.site(s).id
                                                            for s in sole_sites)
        self._bodies = np.array([mj_model.geom_bodyid[mj_model.geom(g).id] for g in sole_geoms])
        self._root = int(mj_model.body_rootid[self._bodies[0]])
        self._ground_z = float(ground_z)
        self._buf = np.zeros(12)  # one buffer, refreshed by one assignment per read
        self.force = self._buf[0:6].reshape(2, 3)
        """(2, 3) total contact force on each sole, world frame [N] (a view)."""
        self.normal = self._buf[6:8]
        """(2,) vertical (world z) force on each sole [N] (a view)."""
        self.cop = self._buf[8:12].reshape(2, 2)
        """(2, 2) each sole's CoP in the world xy plane [m] (sole centre when unloaded)."""
        self._last = [0.0] * 12  # the buffer's values as floats
        self._cop = np.zeros(2)
        self._d: mujoco.MjData | None = None  # the data whose arrays are bound below

    def read(self, d: mujoco.MjData, sole_xy: np.ndarray | None = None) -> None:
        """Refreshes the arrays from the current constraint solution.

        Call right after the constraint solve (``mj_step2``/``mj_forward``), before the next
        collision pass rebuilds ``d.contact``.

        Args:
            d: The data.
            sole_xy: (2, 2) sole centres in the world xy plane [m], used when unloaded;
                ``None`` reads them from the ``sole_sites`` given at construction.

        Raises:
            ConfigError: ``sole_xy`` is None and no ``sole_sites`` were given.
        """
        if sole_xy is None and self._sites is None:
            raise ConfigError("SoleContacts.read needs sole_xy (no sole_sites were given)")
        if d is not self._d:  # views into MjData's fixed buffers, bound once per data
            self._d, self._com = d, d.subtree_com[self._root]
            self._wrench = tuple(d.cfrc_ext[b] for b in self._bodies)
        mujoco.mj_rnePostConstraint(self._m, d)
        # Two soles: plain floats are cheaper than a dozen tiny numpy operations.
        cx, cy, cz = self._com.tolist()
        rz = self._ground_z - cz
        out = self._last
        for side in (0, 1):
            tx, ty, _, fx, fy, fz = self._wrench[side].tolist()
            out[3 * side : 3 * side + 3] = fx, fy, fz
            out[6 + side] = fz
            if fz > MIN_FORCE:  # zero horizontal moment at p = c + (rx, ry, rz)
                out[8 + 2 * side : 10 + 2 * side] = (cx + (rz * fx - ty) / fz,
                                                     cy + (tx + rz * fy) / fz)
            else:
                centre = (sole_xy[side] if sole_xy is not None
                          else d.site_xpos[self._sites[side]])  # type: ignore[index]
                out[8 + 2 * side : 10 + 2 * side] = float(centre[0]), float(centre[1])
        self._buf[:] = out

    def total_cop(self, fallback_xy: np.ndarray, out: np.ndarray) -> None:
        """Fills ``out`` (2,) with the CoP of both soles together [m] (``fallback_xy`` when
        neither sole is loaded)."""
        total = self._last[6] + self._last[7]
        if total > MIN_FORCE:
            np.divide(np.dot(self.normal, self.cop, out=self._cop), total, out=out)
        else:
            out[:] = fallback_xy
