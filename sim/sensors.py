"""The device's sensors simulated on the MuJoCo state: what the low-level controller reads.

:class:`SensorSuite` samples the plant after every physics step (:meth:`SensorSuite.sample`)
and hands out delayed readings (:meth:`SensorSuite.read`), one :class:`SensorReadings` per
tick, refreshed in place:

* joint encoders: joint angle + Gaussian noise, quantised to whole counts;
* pelvis IMU: gyro = pelvis angular velocity (pelvis frame) + bias + noise; accelerometer =
  specific force ``R^T (a + g e_z)`` of the pelvis origin + bias + noise, with ``a`` the
  change of the pelvis velocity over the step (exactly what the integrator applied);
* soles: four load cells per sole carry the bilinear split of the sole's normal force that
  reproduces its CoP; each cell adds noise; the device sums the cells into the sole's force
  and CoP (in the sole frame).

Each sensor has its own :class:`DelayLine` (delay + jitter in whole ticks, readings never
older than the previous one). The figures are in :mod:`sim.sensor_specs`. Random draws come
in blocks refilled in place, so a tick allocates nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim.contact import MIN_FORCE, SoleContacts
from sim.sensor_specs import EncoderSpec, ImuSpec, SensingConfig, SoleSensorSpec

GRAVITY = 9.81
"""Gravity of the MuJoCo model (its default opt.gravity) [m/s^2]."""
_BLOCK = 1024
"""Random draws per refill [-]."""


def ticks(seconds: float, dt: float) -> int:
    """A latency in whole ticks [-]."""
    return round(seconds / dt)


class _Normals:
    """Standard normal draws of a fixed shape, served from blocks refilled in place."""

    def __init__(self, rng: np.random.Generator, shape: tuple[int, ...]) -> None:
        self._rng = rng
        self._buf = np.empty((_BLOCK, *shape))
        self._i = _BLOCK

    def next(self) -> np.ndarray:
        if self._i == _BLOCK:
            self._rng.standard_normal(out=self._buf)
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]


class DelayLine:
    """The samples of one sensor, read back ``delay`` (+ jitter) ticks old.

    Args:
        width: Values per sample.
        delay: Age of a reading [ticks] (>= 0).
        jitter: Largest extra age [ticks]; each read draws one uniformly in ``0..jitter``.
        rng: Random generator for the jitter.
    """

    def __init__(self, width: int, delay: int, jitter: int, rng: np.random.Generator):
        self.delay, self.jitter = int(delay), int(jitter)
        self.size = self.delay + self.jitter + 1
        self._buf = np.zeros((self.size, width))
        self._k = 0  # tick of the newest sample
        self._read = 0  # tick of the last sample read
        self._rng = rng
        self._u = np.empty(_BLOCK)
        self._iu = _BLOCK
        self.value = np.zeros(width)
        """(width,) the last reading (reused buffer)."""
        self.sample_tick = 0
        """Tick at which the last reading was sampled [-]."""

    def reset(self, sample: np.ndarray, tick: int = 0) -> None:
        """Fills the history with ``sample`` (a device at rest since forever) at ``tick``."""
        self._buf[:] = sample
        self._k = self._read = self.sample_tick = tick
        self.value[:] = sample

    def push(self, sample: np.ndarray) -> None:
        """Stores the sample of the next tick."""
        self._k += 1
        self._buf[self._k % self.size] = sample

    def _draw(self) -> int:
        if self._iu == _BLOCK:
            self._rng.random(out=self._u)
            self._iu = 0
        self._iu += 1
        return int(self._u[self._iu - 1] * (self.jitter + 1))

    def read(self) -> np.ndarray:
        """The sample ``delay + jitter`` ticks old, never older than the last one read."""
        age = self.delay + (self._draw() if self.jitter else 0)
        k = max(self._k - age, self._read, self._k - self.size + 1)
        self._read = self.sample_tick = k
        self.value[:] = self._buf[k % self.size]
        return self.value


@dataclass
class SensorReadings:
    """One tick of raw sensor readings (refreshed in place)."""

    t: float = 0.0
    """Device time of the read [s]."""
    joint_q: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """(12,) encoder angles [rad]."""
    joint_tick: int = 0
    """Tick at which the encoders were sampled [-]."""
    gyro: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) angular rate, pelvis frame [rad/s]."""
    accel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) specific force, pelvis frame [m/s^2] (+g along the pelvis z when upright)."""
    imu_tick: int = 0
    """Tick at which the IMU was sampled [-]."""
    sole_force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) LEFT and RIGHT sole normal force: the sum of the cells [N]."""
    sole_cop: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    """(2, 2) each sole's CoP in its own frame (x forward, y left of its centre) [m]; the
    centre when the sole carries less than :data:`sim.contact.MIN_FORCE`."""
    sole_tick: int = 0
    """Tick at which the soles were sampled [-]."""


class SensorSuite:
    """The encoders, the IMU and the force soles of one plant.

    Args:
        mj_model: The plant's model.
        data: The plant's data (its buffers keep their identity: views are bound once).
        contacts: The plant's sole contact reader (refreshed by the plant every step).
        sole_sites: MuJoCo site ids of the LEFT and RIGHT sole centres.
        sole_size: Sole length and width [m].
        pelvis: MuJoCo body id of the pelvis (free joint: qpos/qvel 0-6/0-5).
        config: The sensors.
        extra_delay: Measurement delay added to every sensor [s] (``ddpc eval limits``).
        seed: Seed of the noise, bias and jitter draws.
        joint_qpos: (12,) qpos addresses of the actuated joints (the encoders' joints; a
            plant with passive joints has more); None: 7..18.
    """

    def __init__(self, mj_model: mujoco.MjModel, data: mujoco.MjData, contacts: SoleContacts,
                 sole_sites, sole_size: tuple[float, float], pelvis: int,
                 config: SensingConfig, extra_delay: float = 0.0, seed: int = 0,
                 joint_qpos=None) -> None:
        self.cfg, self.dt = config, float(mj_model.opt.timestep)
        self._contacts = contacts
        # Views into MjData's fixed buffers, bound once (an attribute read makes a new view).
        self._data = data
        self._qpos, self._v_lin, self._w = data.qpos, data.qvel[0:3], data.qvel[3:6]
        self._qj_idx = np.arange(7, 19) if joint_qpos is None else np.asarray(joint_qpos)
        self._R9 = data.xmat[pelvis]
        self._site_pos = tuple(data.site_xpos[s] for s in sole_sites)
        self._site_rot = tuple(data.site_xmat[s] for s in sole_sites)
        self._normal, self._cop = contacts.normal, contacts.cop
        rng = np.random.default_rng(seed)
        enc, imu, sole = config.encoders, config.imu, config.soles
        dt, extra = self.dt, extra_delay
        self._enc_line = DelayLine(12, ticks(enc.delay + extra, dt), ticks(enc.jitter, dt), rng)
        self._imu_line = DelayLine(6, ticks(imu.delay + extra, dt), ticks(imu.jitter, dt), rng)
        self._sole_line = DelayLine(8, ticks(sole.delay + extra, dt), ticks(sole.jitter, dt),
                                    rng)
        self._enc_noise, self._imu_noise, self._cell_noise = (
            _Normals(rng, (12,)), _Normals(rng, (6,)), _Normals(rng, (8,)))
        # Constant biases, drawn once per plant (a device's residual calibration error).
        self._imu_bias = np.concatenate([rng.normal(0.0, imu.gyro_bias, 3),
                                         rng.normal(0.0, imu.accel_bias, 3)])
        rate = 1.0 / dt  # Kalibr: discrete sigma = density * sqrt(1 / dt)
        self._imu_sigma = np.repeat([imu.gyro_noise_density, imu.accel_noise_density], 3) * (
            rate**0.5)
        self._lsb = enc.lsb
        # Cell layout in the sole frame (x forward, y left): corners inset from the edges.
        a = 0.5 * sole_size[0] - sole.cell_inset
        b = 0.5 * sole_size[1] - sole.cell_inset
        self.cell_xy = np.array([[a, b], [a, -b], [-a, b], [-a, -b]])
        """(4, 2) load-cell positions in the sole frame [m]."""
        self._half = (a, b)
        self._enc, self._imu, self._cells = np.zeros(12), np.zeros(6), np.zeros(8)
        self._noisy_enc, self._noisy_cells = bool(enc.noise), bool(sole.cell_noise)
        self._v_prev = [0.0, 0.0, 0.0]
        self.readings = SensorReadings()
        """The last :meth:`read` (reused)."""
        self.tick = 0
        """Ticks sampled since the last reset [-]."""

    @property
    def imu_bias(self) -> np.ndarray:
        """(6,) the constant gyro [rad/s] and accelerometer [m/s^2] biases of this IMU."""
        return self._imu_bias

    # ------------------------------------------------------------------ sampling
    def reset(self, d: mujoco.MjData) -> None:
        """Restarts at the plant's current state, taken as having lasted forever (at rest).

        Args:
            d: The plant's data (the one given at construction).
        """
        self.tick = 0
        self._v_prev = self._v_lin.tolist()
        self._sample(at_rest=True)
        self._enc_line.reset(self._enc)
        self._imu_line.reset(self._imu)
        self._sole_line.reset(self._cells)

    def sample(self) -> None:
        """Samples every sensor on the plant's state after a physics step (once per step)."""
        self.tick += 1
        self._sample(at_rest=False)
        self._enc_line.push(self._enc)
        self._imu_line.push(self._imu)
        self._sole_line.push(self._cells)

    def _sample(self, at_rest: bool) -> None:
        # Hot path (every tick): bound views, plain floats for the 3-vectors.
        enc = self._enc
        self._qpos.take(self._qj_idx, out=enc)
        if self._noisy_enc:
            enc += self.cfg.encoders.noise * self._enc_noise.next()
        if self._lsb:
            enc /= self._lsb
            np.round(enc, out=enc)
            enc *= self._lsb
        v = self._v_lin.tolist()
        if at_rest:
            ax, ay, az = 0.0, 0.0, GRAVITY
        else:
            (vx, vy, vz), (px, py, pz), k = v, self._v_prev, 1.0 / self.dt
            ax, ay, az = (vx - px) * k, (vy - py) * k, (vz - pz) * k + GRAVITY
        self._v_prev = v
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._R9.tolist()
        wx, wy, wz = self._w.tolist()
        imu = self._imu  # gyro, then R^T (a + g e_z)
        imu[:] = (wx, wy, wz, r00 * ax + r10 * ay + r20 * az, r01 * ax + r11 * ay + r21 * az,
                  r02 * ax + r12 * ay + r22 * az)
        imu += self._imu_bias
        imu += self._imu_sigma * self._imu_noise.next()
        self._sample_cells()

    def _sample_cells(self) -> None:
        cells, (a, b) = self._cells, self._half
        normal, cop = self._normal.tolist(), self._cop.tolist()
        out = []
        for side in (0, 1):
            f = normal[side]
            px, py, _ = self._site_pos[side].tolist()
            r00, r01, _, r10, r11, _, _, _, _ = self._site_rot[side].tolist()
            rx, ry = cop[side][0] - px, cop[side][1] - py
            x = r00 * rx + r10 * ry  # R^T (cop - centre) in the sole frame (on the ground)
            y = r01 * rx + r11 * ry
            # Bilinear split: sum = f, moments = f * (x, y); cells 0..3 at (+a+b, +a-b, ...).
            wx, wy = 0.5 * (1.0 + x / a), 0.5 * (1.0 + y / b)
            out += (f * wx * wy, f * wx * (1.0 - wy), f * (1.0 - wx) * wy,
                    f * (1.0 - wx) * (1.0 - wy))
        cells[:] = out
        if self._noisy_cells:
            cells += self.cfg.soles.cell_noise * self._cell_noise.next()

    # ------------------------------------------------------------------ reading
    def read(self, t: float) -> SensorReadings:
        """The delayed readings at device time ``t`` (call once per control tick)."""
        r = self.readings
        r.t = t
        r.joint_q[:] = self._enc_line.read()
        r.joint_tick = self._enc_line.sample_tick
        imu = self._imu_line.read()
        r.gyro[:] = imu[:3]
        r.accel[:] = imu[3:]
        r.imu_tick = self._imu_line.sample_tick
        cells = self._sole_line.read()
        a, b = self._half
        for side in (0, 1):
            c0, c1, c2, c3 = cells[4 * side: 4 * side + 4].tolist()
            f = c0 + c1 + c2 + c3
            r.sole_force[side] = f
            if f > MIN_FORCE:
                r.sole_cop[side] = (a * (c0 + c1 - c2 - c3) / f, b * (c0 - c1 + c2 - c3) / f)
            else:
                r.sole_cop[side] = 0.0
        r.sole_tick = self._sole_line.sample_tick
        return r


def specs_summary(config: SensingConfig, dt: float) -> dict[str, float]:
    """The figures that matter to a reader (per-sample noise, latency) [SI units]."""
    enc, imu, sole = config.encoders, config.imu, config.soles
    return {"encoder_lsb_rad": enc.lsb, "encoder_noise_rad": enc.noise,
            "gyro_noise_rad_s": imu.gyro_noise_density / dt**0.5,
            "accel_noise_m_s2": imu.accel_noise_density / dt**0.5,
            "cell_noise_N": sole.cell_noise, "encoder_delay_s": enc.delay,
            "imu_delay_s": imu.delay, "sole_delay_s": sole.delay}


__all__ = ["DelayLine", "EncoderSpec", "ImuSpec", "SensingConfig", "SensorReadings",
           "SensorSuite", "SoleSensorSpec", "specs_summary"]
