"""Sole contact forces and centres of pressure read from MuJoCo without a Python loop.

With elliptic cones the constraint force of a contact in its own frame is stored at
``efc_force[efc_address : efc_address + dim]``, normal first (what ``mj_contactForce`` would
return); the contact frame's rows are the normal and the two tangents in world coordinates.
All contacts are processed at once with numpy: the cost no longer grows with a Python loop
over contacts (NOTES: such a loop was 15 % of a 1 kHz tick).

The CoP of a sole is the force-weighted mean of its contact points,
``p_cop = sum_i f_i^z p_i / sum_i f_i^z`` (paper, eq. 2), on the ground plane.
"""

from __future__ import annotations

import mujoco
import numpy as np

MIN_FORCE = 1.0
"""Below this normal force [N] a sole counts as unloaded; its CoP is reported at its centre."""


class SoleContacts:
    """Reads per-sole contact wrench summaries from an ``MjData`` in place.

    Args:
        mj_model: The model.
        sole_geoms: Names of the left and right sole geoms.
    """

    def __init__(self, mj_model: mujoco.MjModel, sole_geoms: tuple[str, str]) -> None:
        self._ids = np.array([mj_model.geom(g).id for g in sole_geoms])
        self.force = np.zeros((2, 3))
        """(2, 3) total contact force on each sole, world frame [N]."""
        self.normal = np.zeros(2)
        """(2,) vertical (world z) force on each sole [N]."""
        self.cop = np.zeros((2, 2))
        """(2, 2) each sole's CoP in the world xy plane [m] (sole centre when unloaded)."""
        self.ncontacts = np.zeros(2, dtype=int)
        """(2,) number of contact points per sole [-]."""

    def read(self, d: mujoco.MjData, sole_xy: np.ndarray) -> None:
        """Refreshes the arrays from the current constraint solution.

        Call right after the constraint solve (``mj_step2``/``mj_forward``), before the next
        collision pass rebuilds ``d.contact``.

        Args:
            d: The data.
            sole_xy: (2, 2) sole centres in the world xy plane [m], used when unloaded.
        """
        self.force[:] = 0.0
        self.normal[:] = 0.0
        self.ncontacts[:] = 0
        self.cop[:] = sole_xy
        n = d.ncon
        if n == 0:
            return
        con = d.contact
        geom = con.geom
        adr = con.efc_address
        which = np.full(n, -1)
        sign = np.zeros(n)
        for s in (0, 1):  # two soles: which contacts touch sole s, and as which geom
            g1 = geom[:, 0] == self._ids[s]
            g2 = geom[:, 1] == self._ids[s]
            which[g1 | g2] = s
            sign[g2] = 1.0  # force acts on geom2 along +normal
            sign[g1] = -1.0
        ok = (which >= 0) & (adr >= 0)
        if not ok.any():
            return
        efc = d.efc_force
        fc = np.stack([efc[adr[ok]], efc[adr[ok] + 1], efc[adr[ok] + 2]], axis=1)  # (k, 3)
        frame = con.frame[ok].reshape(-1, 3, 3)  # rows: normal, tangent1, tangent2
        fw = np.einsum("kij,ki->kj", frame, fc) * sign[ok, None]  # world force on the sole
        pos = con.pos[ok]
        side = which[ok]
        for s in (0, 1):
            mask = side == s
            if not mask.any():
                continue
            f = fw[mask]
            self.force[s] = f.sum(axis=0)
            fz = f[:, 2]
            self.normal[s] = fz.sum()
            self.ncontacts[s] = int(mask.sum())
            if self.normal[s] > MIN_FORCE:
                self.cop[s] = fz @ pos[mask, :2] / self.normal[s]

    def total_cop(self, fallback_xy: np.ndarray, out: np.ndarray) -> None:
        """Fills ``out`` (2,) with the CoP of both soles together [m] (``fallback_xy`` when
        neither sole is loaded)."""
        total = self.normal[0] + self.normal[1]
        if total > MIN_FORCE:
            np.divide(self.normal @ self.cop, total, out=out)
        else:
            out[:] = fallback_xy
