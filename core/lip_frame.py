"""Frames of the LIP-MPC baseline: feet along the horizon and the LIP state from an ExoState.

The anchor frame is world-aligned with its origin at the stance sole centre when the plan is
made; along the horizon the stance switches and the feet move (see :mod:`core.lip_mpc`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import DataError
from core.reference import GaitReference, HorizonReference
from core.types import LEFT, RIGHT, ExoState

__all__ = ["AnchorFrame", "anchor_frame", "frame_from_swing", "lip_state_from"]


@dataclass(frozen=True)
class AnchorFrame:
    """Feet along the horizon in the anchor frame (stance sole at plan time = origin)."""

    stance: np.ndarray
    """(N,) stance foot of each point (LEFT/RIGHT)."""
    feet_l: np.ndarray
    """(N, 2) left sole centre at each point [m]."""
    feet_r: np.ndarray
    """(N, 2) right sole centre at each point [m]."""

    @property
    def stance_pos(self) -> np.ndarray:
        """(N, 2) stance sole centre at each point [m]."""
        return np.where((self.stance == LEFT)[:, None], self.feet_l, self.feet_r)


def lip_state_from(state: ExoState, com_velocity: np.ndarray) -> np.ndarray:
    """LIP state [c_x, c_y, v_x, v_y] from an ExoState and a CoM velocity estimate.

    Args:
        state: Current state; its eta gives the CoM relative to the stance foot.
        com_velocity: (2,) or (3,) CoM velocity in the world frame [m/s].
    """
    v = np.asarray(com_velocity, dtype=float).reshape(-1)[:2]
    if state.stance not in (LEFT, RIGHT) or v.shape != (2,) or not np.isfinite(v).all():
        raise DataError("lip_state_from needs a LEFT/RIGHT stance and a finite (2,) velocity")
    c = np.asarray(state.eta, dtype=float)[3 * state.stance : 3 * state.stance + 2]
    return np.array([c[0], c[1], v[0], v[1]])


def frame_from_swing(stances: np.ndarray, swing: np.ndarray) -> AnchorFrame:
    """Feet along the horizon when each new stance sole lands on the previous point's swing target.

    Args:
        stances: (N,) stance foot of each point (LEFT/RIGHT).
        swing: (N, >=2) swing sole relative to the stance sole of each point [m].

    Returns:
        The frame, current stance sole at the origin. The footholds are the running sum of
        the swing targets at the points before each switch (sequential sums, as a loop
        ``ps[k] = ps[k-1] + swing[k-1]`` would do them, so the values are the same).
    """
    st = np.asarray(stances)
    sw = np.asarray(swing, dtype=float)
    if st.ndim != 1 or sw.ndim != 2 or sw.shape[0] != st.size or sw.shape[1] < 2:
        raise DataError(f"frame_from_swing needs stances (N,) and swing (N, 2+), got "
                        f"{st.shape} and {sw.shape}")
    step = np.zeros((st.size, 2))
    switch = np.flatnonzero(st[1:] != st[:-1]) + 1
    step[switch] = sw[switch - 1, :2]
    ps = np.cumsum(step, axis=0)
    other = ps + sw[:, :2]
    left = (st == LEFT)[:, None]
    return AnchorFrame(st, np.where(left, ps, other), np.where(left, other, ps))


def anchor_frame(ref: HorizonReference, gait: GaitReference) -> AnchorFrame:
    """Feet along a reference horizon in the anchor frame (current stance sole at the origin).

    Each new stance sole lands where the previous step's swing target is (swing at tau = 1).
    """
    st = np.asarray(ref.stance)
    n = st.size
    ps = np.zeros((n, 2))
    for k in range(1, n):
        ps[k] = ps[k - 1]
        if st[k] != st[k - 1]:
            ps[k] += gait.swing(int(st[k - 1]), 1.0)[:2]
    other = ps + ref.swing[:, :2]
    left = (st == LEFT)[:, None]
    return AnchorFrame(
        stance=st, feet_l=np.where(left, ps, other), feet_r=np.where(left, other, ps)
    )
