"""Plant options: the documented sources of real-world mismatch, all off by default.

Pure configuration (frozen dataclasses, validated on construction); :class:`sim.plant.Plant`
applies them. See :mod:`sim.plant` for what each option does to the simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.errors import ConfigError
from sim.actuation_options import ActuationOptions, ContactOptions
from sim.sensor_specs import SensingConfig


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of zero-mean Gaussian noise per measured channel (0 = off)."""

    joint_pos: float = 0.0
    """Joint encoders [rad]."""
    joint_vel: float = 0.0
    """Joint velocities [rad/s]."""
    base_orientation: float = 0.0
    """Pelvis orientation, per axis of a small rotation (IMU) [rad]."""
    base_angular_velocity: float = 0.0
    """Pelvis angular velocity (gyro) [rad/s]."""
    base_linear_velocity: float = 0.0
    """Pelvis linear velocity estimate [m/s]."""
    force: float = 0.0
    """Sole vertical forces [N]."""
    cop: float = 0.0
    """Centres of pressure, per axis [m]."""
    com: float = 0.0
    """Whole-body CoM estimate, per axis [m]."""

    @property
    def any(self) -> bool:
        """Whether any channel is noisy."""
        return any(getattr(self, f) > 0.0 for f in self.__dataclass_fields__)


@dataclass(frozen=True)
class PlantOptions:
    """Plant settings; every mismatch source is off by default."""

    name: str = "ideal"
    """The preset these options come from (:mod:`sim.plant_presets`), reported with the
    results ("ideal", "realistic", or "custom") [-]."""
    timestep: float = 0.001
    """Physics time step [s]."""
    torque_limit: float | tuple[float, ...] | None = None
    """Clip |tau| to this, one value or 12 [N m]; None: no clipping in the plant."""
    noise: SensorNoise = field(default_factory=SensorNoise)
    """Measurement noise on what the controller sees."""
    delay: float = 0.0
    """Measurement delay, rounded to whole time steps [s]."""
    user_motion_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Amplitude of the user's HAT CoM motion inside the device, world-aligned xyz [m]."""
    user_motion_frequency: float = 0.5
    """Frequency of the user's motion [Hz]."""
    seed: int = 0
    """Seed of the noise generator [-]."""
    sensing: SensingConfig | None = None
    """The device's sensors (:mod:`sim.sensors`): the controller then reads them through
    the state estimator, and ``delay`` is added to each sensor's own latency; None: the
    controller reads the plant's state (ground truth, with ``noise`` and ``delay``)."""
    actuation: ActuationOptions = field(default_factory=ActuationOptions)
    """Torque lag, torque-speed envelope, joint friction, hip flexibility (all off: ideal
    actuators); :meth:`ActuationOptions.realistic` for the realistic plant."""
    contact: ContactOptions = field(default_factory=ContactOptions)
    """Ground friction and softness (off: the model's); :meth:`ContactOptions.realistic`."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timestep) and 1e-4 <= self.timestep <= 0.01):
            raise ConfigError(f"plant timestep {self.timestep} s is outside 0.0001-0.01 s",
                              field="timestep")
        if not (math.isfinite(self.delay) and 0.0 <= self.delay <= 1.0):
            raise ConfigError(f"plant delay {self.delay} s is outside 0-1 s", field="delay")
        if self.torque_limit is not None:
            lim = np.atleast_1d(np.asarray(self.torque_limit, float))
            if lim.shape not in ((1,), (12,)) or not np.all(np.isfinite(lim)) or np.any(lim <= 0):
                raise ConfigError(f"plant torque_limit must be one or 12 positive numbers [N m],"
                                  f" got {self.torque_limit!r}", field="torque_limit")
        amp = self.user_motion_amplitude
        if len(amp) != 3 or not all(math.isfinite(a) and abs(a) <= 0.1 for a in amp):
            raise ConfigError(f"user_motion_amplitude must be 3 values within 0.1 m, got {amp!r}",
                              field="user_motion_amplitude")
        if not (math.isfinite(self.user_motion_frequency) and self.user_motion_frequency >= 0):
            raise ConfigError("user_motion_frequency must be >= 0 Hz",
                              field="user_motion_frequency")
        if self.sensing is not None and not isinstance(self.sensing, SensingConfig):
            raise ConfigError(f"plant sensing must be a SensingConfig, got {self.sensing!r}",
                              field="sensing")
        for name in SensorNoise.__dataclass_fields__:
            if not getattr(self.noise, name) >= 0.0:
                raise ConfigError(f"noise.{name} must be >= 0", field=f"noise.{name}")

    @property
    def delay_steps(self) -> int:
        """The delay in whole time steps [-]."""
        return round(self.delay / self.timestep)

    @property
    def user_moves(self) -> bool:
        """Whether the user-motion option is on."""
        return any(a != 0.0 for a in self.user_motion_amplitude)
