"""Settings of the simulated exoskeleton (:mod:`sim.exoskeleton`) beyond the plant and the
low-level controller: step length and duration, fall detection, torque-limit persistence."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from core.errors import ConfigError


@dataclass(frozen=True)
class FallConfig:
    """Fall detection thresholds (latching)."""

    com_fraction: float = 0.75
    """Fall when the CoM height drops below this fraction of the standing CoM height [-]."""
    max_tilt: float = 0.5
    """Fall when the pelvis z axis tilts more than this from vertical [rad]."""

    def __post_init__(self) -> None:
        if not 0.0 < self.com_fraction < 1.0:
            raise ConfigError("FallConfig.com_fraction must lie in (0, 1)")
        if not 0.0 < self.max_tilt < math.pi / 2:
            raise ConfigError("FallConfig.max_tilt must lie in (0, pi/2) rad")


@dataclass(frozen=True)
class ExoConfig:
    """Settings of the simulated exoskeleton beyond the plant and controller."""

    step_length: float = 0.12
    """Initial step length [m]."""
    duration: float = 1.0
    """Step duration [s]."""
    fall: FallConfig = field(default_factory=FallConfig)
    """Fall detection."""
    limit_persistence: float = 0.05
    """Torque saturation lasting this long latches :attr:`Fault.LIMIT` [s]."""
