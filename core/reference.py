"""Gait references for the planners: the nominal step as Bezier curves, and the DDPC
reference trajectories of the paper (section IV-A).

Frames: positions are relative to the stance sole centre, axes aligned with the world
(straight walking, yaw ~ 0). A :class:`GaitReference` stores the LEFT-stance periodic step;
right stance is its mirror image (y, roll and yaw change sign).

Along a planning horizon the phase runs past 1: the step ends, the stance switches, and the
new stance foot stands where the swing foot landed, so every reference point is expressed
relative to the stance foot of its own step and then in both foot frames:
``eta = (com - p_l, com - p_r)`` and ``mu = (cop - p_l, cop - p_r)`` with the CoP reference on
the stance sole centre: ``(-p_sw, 0, 0)`` in right stance, ``(0, 0, -p_sw)`` in left stance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.bezier import bernstein_basis, bezier_eval
from core.errors import DataError
from core.types import ETA_DIM, LEFT, MU_DIM, RIGHT, PlanSegment

_MIRROR_POS = np.array([1.0, -1.0, 1.0])
_MIRROR_RPY = np.array([-1.0, 1.0, -1.0])


@dataclass(frozen=True)
class GaitReference:
    """The nominal periodic step, left stance, as Bezier curves in the phase tau in [0, 1]."""

    step_length: float
    """Forward distance between consecutive footholds [m]."""
    step_width: float
    """Lateral distance between the two sole centres [m]."""
    duration: float
    """Step duration t_d [s]."""
    com_height: float
    """Nominal CoM height above the ground [m]."""
    alpha_com: np.ndarray
    """(3, n+1) CoM relative to the stance sole centre [m]."""
    alpha_swing: np.ndarray
    """(3, n+1) swing sole centre relative to the stance sole centre [m]."""
    alpha_pelvis: np.ndarray
    """(3, n+1) pelvis roll, pitch, yaw [rad]."""
    alpha_swing_rot: np.ndarray
    """(3, n+1) swing sole roll, pitch, yaw [rad]."""
    name: str = ""
    """Free-form provenance (profile, generator) [-]."""

    def __post_init__(self) -> None:
        for field in ("alpha_com", "alpha_swing", "alpha_pelvis", "alpha_swing_rot"):
            a = np.asarray(getattr(self, field), dtype=float)
            if a.ndim != 2 or a.shape[0] != 3 or not np.isfinite(a).all():
                raise DataError(f"GaitReference.{field} must be a finite (3, n+1) array")
            object.__setattr__(self, field, a)
        if not (self.duration > 0 and self.step_width > 0 and self.com_height > 0):
            raise DataError("GaitReference needs duration, step_width and com_height > 0")

    def com(self, stance: int, tau: np.ndarray | float) -> np.ndarray:
        """CoM relative to the stance sole [m]: (3,) or (M, 3)."""
        return bezier_eval(self.alpha_com, tau) * (_MIRROR_POS if stance == RIGHT else 1.0)

    def swing(self, stance: int, tau: np.ndarray | float) -> np.ndarray:
        """Swing sole centre relative to the stance sole [m]: (3,) or (M, 3)."""
        return bezier_eval(self.alpha_swing, tau) * (_MIRROR_POS if stance == RIGHT else 1.0)

    def pelvis_rpy(self, stance: int, tau: np.ndarray | float) -> np.ndarray:
        """Pelvis roll, pitch, yaw [rad]."""
        return bezier_eval(self.alpha_pelvis, tau) * (_MIRROR_RPY if stance == RIGHT else 1.0)

    def swing_rpy(self, stance: int, tau: np.ndarray | float) -> np.ndarray:
        """Swing sole roll, pitch, yaw [rad]."""
        return bezier_eval(self.alpha_swing_rot, tau) * (_MIRROR_RPY if stance == RIGHT else 1.0)

    def to_dict(self) -> dict:
        """Plain-data form (lists) for files and messages."""
        return {
            "step_length": self.step_length,
            "step_width": self.step_width,
            "duration": self.duration,
            "com_height": self.com_height,
            "alpha_com": self.alpha_com.tolist(),
            "alpha_swing": self.alpha_swing.tolist(),
            "alpha_pelvis": self.alpha_pelvis.tolist(),
            "alpha_swing_rot": self.alpha_swing_rot.tolist(),
            "name": self.name,
        }

    @classmethod
    def from_dict(cls, d: dict) -> GaitReference:
        """Inverse of :meth:`to_dict`; raises DataError on missing fields."""
        try:
            return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d or k != "name"})
        except KeyError as exc:
            raise DataError(f"gait reference is missing field {exc}") from None


PERIODIC_FROM_STEP = 2
"""Touchdowns after which a walk follows the periodic gait that the references describe [-].

The walk starts with 1.5 s of double support and a half step (step 0) planned by the ZMP
preview, then full steps. Measured on the nominal gait of randomized models 100 and 101 at
0.10, 0.15 and 0.19 m steps: the measured CoM is 33-58 mm (x) from the periodic Bezier
reference during step 1 and within 2 mm of its steady offset from step 2 on. Planners that
track the periodic reference start at step 2; before, the low-level controller follows its own
start plan (a planner starting at step 1 pulled the CoM 2-4 cm back to the periodic reference
and put the CoP at the heel for 2-3 steps)."""


@dataclass(frozen=True)
class HorizonReference:
    """References over a planning horizon of N points (arrays indexed by point k)."""

    r_eta: np.ndarray
    """(N, 6) CoM reference relative to the left and right foot [m]."""
    r_mu: np.ndarray
    """(N, 4) CoP reference relative to the left and right foot [m]."""
    stance: np.ndarray
    """(N,) stance foot of each point (LEFT/RIGHT)."""
    tau: np.ndarray
    """(N,) phase of each point within its own step [-]."""
    swing: np.ndarray
    """(N, 3) swing sole relative to the stance sole of each point [m]."""


def horizon_phases(stance: int, tau0: float, dt: float, n: int, duration: float):
    """Phase and stance of each horizon point: tau past 1 switches to the next step.

    Returns:
        (tau (N,), stance (N,)) with tau in [0, 1].
    """
    tau = tau0 + np.arange(n) * (dt / duration)
    steps_ahead = np.maximum(np.ceil(tau - 1.0), 0.0)  # tau == 1 stays in the current step
    tau = tau - steps_ahead
    stance_k = np.where(steps_ahead.astype(int) % 2 == 0, stance, 1 - stance)
    return tau, stance_k


def ddpc_reference(
    gait: GaitReference, stance: int, tau0: float, dt: float, n: int
) -> HorizonReference:
    """CoM and CoP references of the paper over N points spaced dt from phase tau0.

    Args:
        gait: The nominal step.
        stance: Stance foot now (LEFT/RIGHT).
        tau0: Phase now [-].
        dt: Spacing of the points [s].
        n: Number of points N.
    """
    if stance not in (LEFT, RIGHT):
        raise DataError(f"stance must be LEFT (0) or RIGHT (1), got {stance}")
    tau, stance_k = horizon_phases(stance, tau0, dt, n, gait.duration)
    com, swing = _com_and_swing(gait, tau)
    right = (stance_k == RIGHT)[:, None]
    mirror = np.where(right, _MIRROR_POS, 1.0)
    com *= mirror
    swing *= mirror
    # Stance foot at the origin, the other foot at p_sw.
    rel = com - swing
    r_eta = np.empty((n, ETA_DIM))
    r_eta[:, 0:3] = np.where(right, rel, com)
    r_eta[:, 3:6] = np.where(right, com, rel)
    r_mu = np.empty((n, MU_DIM))
    r_mu[:, 0:2] = np.where(right, -swing[:, :2], 0.0)
    r_mu[:, 2:4] = np.where(right, 0.0, -swing[:, :2])
    return HorizonReference(r_eta=r_eta, r_mu=r_mu, stance=stance_k, tau=tau, swing=swing)


def _com_and_swing(gait: GaitReference, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left-stance CoM and swing sole at the phases ``tau``, (N, 3) each: one Bernstein basis
    for both curves when their degrees agree (the same products as two ``bezier_eval``)."""
    deg = gait.alpha_com.shape[1] - 1
    if gait.alpha_swing.shape[1] - 1 != deg:
        return bezier_eval(gait.alpha_com, tau), bezier_eval(gait.alpha_swing, tau)
    basis = bernstein_basis(tau, deg)
    return basis @ gait.alpha_com.T, basis @ gait.alpha_swing.T


def nominal_segment(
    gait: GaitReference, stance: int, tau0: float, t0: float, dt: float, n: int, seq: int = 0
) -> PlanSegment:
    """The nominal gait as a plan segment (the 'nominal' controller: no planner)."""
    ref = ddpc_reference(gait, stance, tau0, dt, n)
    return PlanSegment(
        t0=t0,
        dt=dt,
        eta=ref.r_eta,
        mu=ref.r_mu,
        source="nominal",
        seq=seq,
        stamp=t0,
        stance=stance,
    )
