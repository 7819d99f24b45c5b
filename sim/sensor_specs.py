"""What the device's sensors are: joint encoders, a pelvis IMU and force-sensing soles.

Pure configuration (frozen dataclasses, validated on construction); :mod:`sim.sensors`
simulates them. Every default is the figure of the realistic plant, with its source in the
field's docstring (collected in ``docs/plant.md``); zero switches an element off, so that
each one can be switched on alone (:meth:`SensingConfig.perfect` is all of them off).

Delays and jitters are whole control ticks (1 ms): a reading's age is ``delay`` plus a
jitter drawn uniformly from ``{0, dt, ..., jitter}``, and a reading is never older than the
one before it (a receiver keeps the newest sample it has).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from core.errors import ConfigError

DEG = math.pi / 180.0
G0 = 9.80665
"""Standard gravity, for datasheet figures in g [m/s^2]."""


def _check(obj, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise ConfigError(f"{type(obj).__name__}.{name} must be finite and >= 0, got "
                              f"{value!r}", field=name)
    for name in ("delay", "jitter"):
        if getattr(obj, name) > 0.05:
            raise ConfigError(f"{type(obj).__name__}.{name} {getattr(obj, name)} s is above "
                              "0.05 s: not a sensor latency", field=name)


@dataclass(frozen=True)
class EncoderSpec:
    """One absolute encoder on each joint's output side, read on the device's EtherCAT bus."""

    resolution_bits: int = 17
    """Counts per turn = 2**bits, 0 = no quantisation [-]. 17 bits (4.8e-5 rad) is the
    single-turn resolution class of joint-side absolute encoders on actuated orthoses and
    humanoids (e.g. RLS AksIM-2 17-20 bit, Renishaw RESOLUTE 18-32 bit datasheets); we take
    the low end."""
    noise: float = 2.4e-5
    """Gaussian reading noise before quantisation [rad]: half a count of the 17-bit
    encoder (its datasheet class quotes about 1 count of jitter peak to peak)."""
    delay: float = 0.001
    """Age of a reading [s]: one bus cycle, sampled in cycle k and used in cycle k+1
    (EtherCAT process data at the 1 kHz control rate)."""
    jitter: float = 0.0
    """Extra random age [s]: none, EtherCAT distributed clocks synchronise the sampling of
    every node to well under 1 us (EtherCAT Technology Group, ETG.1000)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.resolution_bits, int) and 0 <= self.resolution_bits <= 32):
            raise ConfigError("EncoderSpec.resolution_bits must be an int in 0-32",
                              field="resolution_bits")
        _check(self, ("noise", "delay", "jitter"))

    @property
    def lsb(self) -> float:
        """One count [rad] (0 without quantisation)."""
        return 2.0 * math.pi / 2**self.resolution_bits if self.resolution_bits else 0.0


@dataclass(frozen=True)
class ImuSpec:
    """A 6-axis MEMS IMU at the pelvis origin, axes along the pelvis frame, sampled at 1 kHz.

    Discrete noise per sample is ``density * sqrt(1 / dt)`` (the continuous-to-discrete rule
    of the Kalibr IMU noise model, ethz-asl/kalibr wiki "IMU Noise Model").
    """

    gyro_noise_density: float = 0.014 * DEG
    """Gyro white noise [rad/s/sqrt(Hz)]: 0.014 deg/s/sqrt(Hz), the Bosch BMG160 gyroscope
    (Bosch CISS manual, section 4.11.2; Bosch Sensortec's support states the BMI088's gyro
    is the BMG160), 5.5e-3 rad/s per 1 kHz sample."""
    gyro_bias: float = 0.075 * DEG
    """Standard deviation of the constant gyro bias left after the device's standstill
    calibration [rad/s]: the zero-rate offset drifts 0.015 deg/s/K with temperature (same
    source); 5 K of warm-up after the calibration gives 0.075 deg/s (1.3e-3 rad/s)."""
    accel_noise_density: float = 120e-6 * G0
    """Accelerometer white noise [m/s^2/sqrt(Hz)]: 120 ug/sqrt(Hz), the Bosch BMA280
    (Bosch CISS manual, section 4.11.1), 0.037 m/s^2 per 1 kHz sample."""
    accel_bias: float = 5e-3 * G0
    """Standard deviation of the constant accelerometer bias [m/s^2]: 5 mg, a tenth of the
    +-50 mg lifetime zero-g offset of that accelerometer (same source) left after the
    device's standing calibration of its IMU mounting (our choice); it tilts the estimated
    gravity by bias/g (about 0.3 deg), which no filter can observe."""
    delay: float = 0.002
    """Age of a reading [s]: 2 ms, the IMU delay of the exoskeleton + patient example of
    the Wandercraft-origin simulator (NOTES.md), which also covers the sensor's own digital
    low-pass group delay (BMI088 gyro at 2 kHz ODR / 230 Hz bandwidth)."""
    jitter: float = 0.001
    """Extra random age [s]: the IMU runs on its own clock, not the bus's, so the newest
    sample the controller finds is up to one sample period (1 ms) older."""

    def __post_init__(self) -> None:
        _check(self, ("gyro_noise_density", "gyro_bias", "accel_noise_density", "accel_bias",
                      "delay", "jitter"))


@dataclass(frozen=True)
class SoleSensorSpec:
    """Four strain-gauge load cells under each sole plate, at the corners of a rectangle.

    Each cell reads its share of the sole's normal force (the bilinear split that gives the
    contact's force and CoP); the device sums them into the sole's force and CoP.
    """

    cell_inset: float = 0.02
    """Cell centres this far inside the sole's edges [m] (our layout choice)."""
    cell_noise: float = 2.0
    """Gaussian noise per cell and sample [N]: 0.2 % of a 1 kN cell's full scale, a
    strain-gauge cell with a 1 kHz bridge amplifier (accuracy class of industrial
    compression load cells; force-sensing resistors are 10x worse)."""
    delay: float = 0.002
    """Age of a reading [s]: the bridge amplifier's anti-alias filter (about 1 ms group
    delay) plus one bus cycle."""
    jitter: float = 0.001
    """Extra random age [s]: the amplifier's ADC is not synchronised to the bus (up to one
    1 kHz sample period)."""

    def __post_init__(self) -> None:
        _check(self, ("cell_inset", "cell_noise", "delay", "jitter"))


@dataclass(frozen=True)
class SensingConfig:
    """The device's sensors; the controller reads nothing else."""

    encoders: EncoderSpec = field(default_factory=EncoderSpec)
    """Joint encoders."""
    imu: ImuSpec = field(default_factory=ImuSpec)
    """Pelvis IMU."""
    soles: SoleSensorSpec = field(default_factory=SoleSensorSpec)
    """Force-sensing soles."""

    @classmethod
    def perfect(cls, **elements) -> SensingConfig:
        """Every element off (exact, undelayed sensors), then ``elements`` (e.g.
        ``imu=ImuSpec(...)``) switched on: the sensing path with nothing lost."""
        off = cls(EncoderSpec(resolution_bits=0, noise=0.0, delay=0.0),
                  ImuSpec(**{f.name: 0.0 for f in fields(ImuSpec)}),
                  SoleSensorSpec(cell_noise=0.0, delay=0.0, jitter=0.0))
        return cls(**{f.name: elements.get(f.name, getattr(off, f.name)) for f in fields(cls)})
