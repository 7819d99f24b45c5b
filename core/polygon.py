"""CoP limits: the support polygon of the stance sole, expressed in both foot frames.

The sole is a rectangle ``length x width`` centred at the sole-centre site; the allowed CoP
region keeps ``margin`` from its edges. Foot frames are world-aligned (the yaw of both feet is
taken equal, as in straight walking), so the CoP box of the stance foot, written relative to
the other foot, is the same box shifted by the foot offset:

    mu_stance in [-h, h],   mu_other = mu_stance + (p_stance - p_other) in the shifted box.

Halfspace rows (``A mu_xy <= b``) for a yawed sole are given by :func:`sole_halfspaces`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError, DataError
from core.types import LEFT, RIGHT

__all__ = ["CopBounds", "SoleGeometry", "cop_bounds", "horizon_cop_bounds", "sole_halfspaces"]


@dataclass(frozen=True)
class SoleGeometry:
    """Rectangular sole and the CoP margin kept inside it."""

    length: float = 0.30
    """Sole length along the foot x axis [m]."""
    width: float = 0.14
    """Sole width along the foot y axis [m]."""
    margin: float = 0.02
    """Distance kept between the CoP and the sole edge [m]."""

    def __post_init__(self) -> None:
        if not (self.length > 0 and self.width > 0):
            raise ConfigError(f"sole size must be > 0, got {self.length} x {self.width} m")
        if not (0 <= self.margin < min(self.length, self.width) / 2):
            raise ConfigError(
                f"CoP margin {self.margin} m must be >= 0 and below half the sole width "
                f"{self.width / 2} m",
                field="margin",
            )

    @property
    def half_extent(self) -> np.ndarray:
        """(2,) allowed CoP half-extent (x, y) around the sole centre [m]."""
        return np.array([self.length / 2 - self.margin, self.width / 2 - self.margin])


@dataclass(frozen=True)
class CopBounds:
    """Box bounds on mu = (CoP rel. left xy, CoP rel. right xy) [m]."""

    lb: np.ndarray
    """Lower bounds, shape (4,) or (N, 4) [m]."""
    ub: np.ndarray
    """Upper bounds, same shape [m]."""


def _xy(p: object, name: str) -> np.ndarray:
    arr = np.asarray(p, dtype=float).reshape(-1)[:2]
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise DataError(f"{name} must hold a finite (x, y) position [m], got {p!r}")
    return arr


def cop_bounds(stance: int, foot_l: object, foot_r: object, sole: SoleGeometry) -> CopBounds:
    """CoP box of the stance sole in both foot frames.

    Args:
        stance: LEFT or RIGHT.
        foot_l: Left sole centre, (x, y[, z]) in the world [m].
        foot_r: Right sole centre, (x, y[, z]) in the world [m].
        sole: Sole geometry.

    Returns:
        Bounds of shape (4,).
    """
    if stance not in (LEFT, RIGHT):
        raise DataError(f"stance must be LEFT (0) or RIGHT (1), got {stance!r}")
    pl, pr = _xy(foot_l, "foot_l"), _xy(foot_r, "foot_r")
    h = sole.half_extent
    ps = pl if stance == LEFT else pr
    lb = np.concatenate([ps - pl - h, ps - pr - h])
    ub = np.concatenate([ps - pl + h, ps - pr + h])
    return CopBounds(lb=lb, ub=ub)


def horizon_cop_bounds(
    stances: object, feet_l: object, feet_r: object, sole: SoleGeometry
) -> CopBounds:
    """Per-step CoP boxes over a horizon that may cross foot switches.

    Args:
        stances: (N,) stance foot at each step (LEFT/RIGHT).
        feet_l: (N, 2) left sole centre at each step, world xy [m].
        feet_r: (N, 2) right sole centre at each step, world xy [m].
        sole: Sole geometry.

    Returns:
        Bounds of shape (N, 4).
    """
    st = np.asarray(stances)
    fl = np.asarray(feet_l, dtype=float)[:, :2]
    fr = np.asarray(feet_r, dtype=float)[:, :2]
    if st.ndim != 1 or fl.shape != (st.size, 2) or fr.shape != (st.size, 2):
        raise DataError(
            f"stances (N,), feet_l and feet_r (N, 2) must agree, got {st.shape}, {fl.shape}, "
            f"{fr.shape}"
        )
    if not np.isin(st, (LEFT, RIGHT)).all():
        raise DataError("stances must be LEFT (0) or RIGHT (1)")
    ps = np.where((st == LEFT)[:, None], fl, fr)
    h = sole.half_extent
    lb = np.hstack([ps - fl - h, ps - fr - h])
    ub = np.hstack([ps - fl + h, ps - fr + h])
    return CopBounds(lb=lb, ub=ub)


def sole_halfspaces(yaw: float, sole: SoleGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Halfspace rows A c <= b of the allowed CoP region of a sole yawed by ``yaw`` [rad].

    ``c`` is the CoP relative to the sole centre in the world-aligned frame.

    Returns:
        A of shape (4, 2) and b of shape (4,) [m].
    """
    c, s = np.cos(yaw), np.sin(yaw)
    ex, ey = np.array([c, s]), np.array([-s, c])
    h = sole.half_extent
    A = np.vstack([ex, -ex, ey, -ey])
    b = np.array([h[0], h[0], h[1], h[1]])
    return A, b
