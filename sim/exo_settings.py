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
    """The controller's torque clip cutting this long latches :attr:`Fault.LIMIT` [s]."""
    drive_limit_persistence: float = 0.2
    """A drive cutting its joint's command (static torque limit or torque-speed envelope)
    this long without a break latches :attr:`Fault.LIMIT` [s]. Longer than the controller's
    rule: a drive at its peak through a touchdown transient still delivers its peak, the
    default user's nominal walks on the realistic plant cut the ankle drives at touchdown for
    up to 33 / 62 / 71 ms (0.10 / 0.12 / 0.15 m steps, 11 s), while drives that cannot carry
    the gait's load cut for much longer (1.90 m / 90 kg: knees and ankle rolls 264-443 ms at
    0.12 m, 600-645 ms at 0.15 m, where it falls). A fifth of a 1 s step separates the two."""
