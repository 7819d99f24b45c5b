"""Randomized user models (paper, section V-A).

From a profile and a seed, the CoM offset and the inertia of each of the user's segments
(HAT, thighs, shanks, feet) are perturbed while every mass, hence the total mass, stays fixed.
The controller keeps using the nominal model; only the plant gets the randomized one.

Perturbation of one segment (body-frame axes of the link it rides on):
    * CoM shift: uniform in [-com_shift_x, com_shift_x] along x (fore-aft) and in
      [-com_shift_yz, com_shift_yz] along y and z.
    * Inertia: all principal moments scaled by one factor uniform in
      [1 - inertia_scale, 1 + inertia_scale] (one common factor keeps the triangle
      inequality of the moments, so the inertia stays physically valid).

With the defaults, the 50 seeds 0..49 spread the standing CoM x of the default profile over
about 1.6 cm, like the paper's [-0.122, -0.106] m (see :func:`standing_com_x_samples`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError
from sim.anthropometry import RigidBody

USER_SEGMENTS = ("hat", "thigh_l", "shank_l", "foot_l", "thigh_r", "shank_r", "foot_r")
"""The user's segments a randomization perturbs, in the order the random draws are made."""


@dataclass(frozen=True)
class ModelRandomization:
    """How one randomized model differs from the nominal one."""

    seed: int
    """Seed of the random generator; the same seed gives the same model [-]."""
    com_shift_x: float = 0.023
    """Half-width of the uniform fore-aft CoM shift of each user segment [m]."""
    com_shift_yz: float = 0.01
    """Half-width of the uniform lateral and vertical CoM shift of each user segment [m]."""
    inertia_scale: float = 0.3
    """Half-width of the uniform relative change of each segment's inertia [-]."""

    def __post_init__(self) -> None:
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ConfigError(f"randomization seed must be an int >= 0, got {self.seed!r}")
        for name, hi in (("com_shift_x", 0.2), ("com_shift_yz", 0.2), ("inertia_scale", 0.9)):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= hi):
                raise ConfigError(
                    f"randomization {name} {value!r} is outside 0-{hi}", field=name, value=value
                )

    def perturbations(self) -> dict[str, tuple[np.ndarray, float]]:
        """Segment name -> (CoM shift (3,) [m], inertia factor [-]), drawn from the seed."""
        rng = np.random.default_rng(self.seed)
        half = np.array([self.com_shift_x, self.com_shift_yz, self.com_shift_yz])
        out: dict[str, tuple[np.ndarray, float]] = {}
        for name in USER_SEGMENTS:
            shift = rng.uniform(-1.0, 1.0, 3) * half
            factor = 1.0 + rng.uniform(-1.0, 1.0) * self.inertia_scale
            out[name] = (shift, float(factor))
        return out


def perturb(body: RigidBody, shift: np.ndarray, factor: float) -> RigidBody:
    """The same mass with its CoM moved by ``shift`` [m] and its inertia scaled by ``factor``."""
    return RigidBody(body.mass, np.asarray(body.com, float) + shift, body.inertia * factor)


def standing_com_x_samples(profile, seeds=range(50), **kwargs) -> np.ndarray:
    """Standing CoM x relative to the sole-centre midpoint for randomized models [m].

    Args:
        profile: A :class:`sim.profile.UserProfile`.
        seeds: The seeds to draw (default 0..49, the paper's 50 models).
        **kwargs: Further :class:`ModelRandomization` fields.

    Returns:
        (len(seeds),) CoM x of each randomized model in the nominal standing configuration.
    """
    from sim.model import standing_com_offset  # model imports this module

    return np.array(
        [standing_com_offset(profile, ModelRandomization(int(s), **kwargs))[0] for s in seeds]
    )
