"""The device's state estimator: raw sensor readings -> the state the controller works on.

Runs on the controller's nominal model, every 1 kHz tick, on :class:`sim.sensors.SensorReadings`:

* joints: encoder angles; rates from the encoder difference over the samples' own times,
  low-passed (first order, ``joint_velocity_cutoff``);
* orientation: the gyro (less the bias estimate) integrated on the unit quaternion, with a
  velocity-aided tilt correction: the accelerometer, rotated to the world and less gravity,
  is integrated into the pelvis velocity and compared with the velocity the leg kinematics
  of the loaded soles give; a tilt error leaks gravity into that integral, and the
  correction ``k_tilt (e_z x (v_kin - v))`` turns it back (true accelerations cancel, so
  walking does not tilt the estimate, as it would a plain accelerometer-levelling filter).
  Yaw is not observable: it drifts with the gyro's z bias (the paper's "IMU drifting");
* pelvis velocity: that integral, pulled towards the leg kinematics at ``velocity_gain``;
* pelvis position: leg odometry. Each loaded sole keeps the world position it had when it
  was last unloaded (its anchor); the pelvis is the load-weighted mean of ``anchor - FK``;
  an unloaded sole's anchor follows the kinematics;
* CoM, sole poses: the nominal model's kinematics at the estimated configuration (never the
  plant's); sole forces and CoPs: the load cells, the CoPs put in the world by the sole
  poses.

The odometry frame starts (:meth:`StateEstimator.reset`) with roll and pitch from the
accelerometer, yaw 0 and the sole-centre midpoint at the origin, as the plant's standing
pose does. Work buffers are allocated once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.errors import ConfigError
from sim.contact import MIN_FORCE
from sim.measurement import Measurement
from sim.sensors import GRAVITY, SensorReadings

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class EstimatorConfig:
    """Gains and filters of the state estimator."""

    joint_velocity_cutoff: float | tuple[float, ...] = 100.0
    """Cut-off of the first-order low-pass on the differenced encoder angles, one value or
    one per leg joint (hip yaw, roll, pitch, knee, ankle pitch, roll) [Hz]."""
    velocity_gain: float = 2.0
    """Rate at which the pelvis velocity is pulled towards the leg kinematics [1/s]."""
    tilt_gain: float = 0.1
    """Tilt correction per unit velocity disagreement [rad/s per m/s]; with
    ``velocity_gain`` it sets the tilt loop: natural frequency sqrt(g k_tilt) ~ 1 rad/s,
    damping ratio ~ velocity_gain / (2 sqrt(g k_tilt)) ~ 1. Chosen on the tuning models: at
    0.4 (2 rad/s) a sole rolling while it unloads in double support (its kinematic velocity
    then is not the pelvis's) tilted the estimate by 20 mrad; at 0.1 by under 1 mrad."""
    bias_gain: float = 0.2
    """Rate at which the gyro bias estimate absorbs a lasting tilt correction [1/s]: a
    roll/pitch gyro bias b leaves a tilt error of about velocity_gain b / (tilt_gain g)
    (2 b s) that decays with the loop's slowest poles (-0.3 +- 0.2j 1/s)."""
    contact_force: float = 0.05
    """A sole with less normal force than this share of the weight is not a contact (its
    anchor follows the kinematics) [-]."""

    def __post_init__(self) -> None:
        fc = np.atleast_1d(np.asarray(self.joint_velocity_cutoff, float))
        if fc.shape not in ((1,), (6,)) or not (np.all(np.isfinite(fc)) and np.all(fc > 0)):
            raise ConfigError("EstimatorConfig.joint_velocity_cutoff must be one or 6 values "
                              "> 0 Hz", field="joint_velocity_cutoff")
        for name in ("velocity_gain", "tilt_gain", "bias_gain", "contact_force"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"EstimatorConfig.{name} must be finite and >= 0",
                                  field=name)


def _rot(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """Row-major rotation matrix of the unit quaternion (x, y, z, w)."""
    xx, yy, zz, xy, xz, yz, wx, wy, wz = (x * x, y * y, z * z, x * y, x * z, y * z,
                                          w * x, w * y, w * z)
    return (1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy))


def _integrate(q: list[float], wx: float, wy: float, wz: float, dt: float) -> None:
    """q <- q * exp(omega dt / 2) for a body-frame rate omega, in place, renormalised."""
    ax, ay, az = wx * dt, wy * dt, wz * dt
    angle = math.sqrt(ax * ax + ay * ay + az * az)
    if angle < 1e-12:
        return
    s = math.sin(0.5 * angle) / angle
    bx, by, bz, bw = ax * s, ay * s, az * s, math.cos(0.5 * angle)
    x, y, z, w = q
    x, y, z, w = (w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
                  w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz)
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    q[:] = (x * n, y * n, z * n, w * n)


class StateEstimator:
    """Fuses the sensor readings into a :class:`sim.measurement.Measurement`.

    Args:
        model: The controller's (nominal) Pinocchio model, free-flyer root.
        sole_frames: Frame names of the LEFT and RIGHT sole centres.
        config: Gains and filters.
        dt: Control period [s].
    """

    def __init__(self, model: pin.Model, sole_frames: tuple[str, str],
                 config: EstimatorConfig, dt: float) -> None:
        self.model, self.data, self.cfg, self.dt = model, model.createData(), config, dt
        self.sole_ids = tuple(model.getFrameId(n) for n in sole_frames)
        self._f_contact = config.contact_force * float(pin.computeTotalMass(model)) * GRAVITY
        fc = np.broadcast_to(np.asarray(config.joint_velocity_cutoff, float), (6,))
        self._alpha = 1.0 - np.exp(-2.0 * math.pi * np.tile(fc, 2) * dt)  # (12,) per joint
        self._q = pin.neutral(model)  # (19,) base at the origin, estimated attitude
        self._v = np.zeros(18)  # (18,) base linear velocity 0, estimated rates
        self.quat = [0.0, 0.0, 0.0, 1.0]
        """Attitude estimate (x, y, z, w)."""
        self.bias = [0.0, 0.0, 0.0]
        """Gyro bias estimate, pelvis frame [rad/s]."""
        self.v_world = [0.0, 0.0, 0.0]
        """Pelvis velocity estimate, world frame [m/s]."""
        self.p = [0.0, 0.0, 0.0]
        """Pelvis position estimate, world (odometry) frame [m]."""
        self.anchors = np.zeros((2, 3))
        """(2, 3) world positions of the sole centres the odometry holds [m]."""
        self._w_corr = (0.0, 0.0, 0.0)  # tilt correction of the last tick (pelvis frame)
        self._qj_prev = np.zeros(12)
        self._qd_raw = np.zeros(12)
        self._tick_prev = 0
        self.meas = Measurement()
        """The estimate (reused; refreshed by :meth:`update`)."""
        d = self.data  # live references, refreshed by every kinematics pass
        self._oMf = tuple(d.oMf[i] for i in self.sole_ids)
        self._com, self._vcom = d.com[0], d.vcom[0]

    # ------------------------------------------------------------------ start
    def reset(self, r: SensorReadings, tau: np.ndarray | None = None) -> Measurement:
        """Starts over at rest: attitude from the accelerometer, yaw 0, soles' midpoint at
        the origin; returns the first estimate."""
        ux, uy, uz = r.accel.tolist()
        roll, pitch = math.atan2(uy, uz), math.atan2(-ux, math.hypot(uy, uz))
        coeffs = pin.Quaternion(pin.rpy.rpyToMatrix(roll, pitch, 0.0)).coeffs()
        self.quat[:] = coeffs.tolist()
        self.bias[:] = (0.0, 0.0, 0.0)
        self.v_world[:] = (0.0, 0.0, 0.0)
        self._w_corr = (0.0, 0.0, 0.0)
        self._qj_prev[:] = r.joint_q
        self._qd_raw[:] = 0.0
        self.meas.v[3:] = 0.0
        self._tick_prev = r.joint_tick
        self._kinematics(r, np.zeros(3))
        mid = 0.5 * (self._oMf[0].translation + self._oMf[1].translation)
        self.p[:] = (-mid).tolist()
        for i in (0, 1):
            self.anchors[i] = self._oMf[i].translation - mid
        self._fill(r, tau)
        return self.meas

    # ------------------------------------------------------------------ every tick
    def _joint_rates(self, r: SensorReadings) -> np.ndarray:
        qd = self.meas.v[6:]
        if r.joint_tick != self._tick_prev:
            raw = self._qd_raw
            np.subtract(r.joint_q, self._qj_prev, out=raw)
            raw /= (r.joint_tick - self._tick_prev) * self.dt
            raw -= qd
            raw *= self._alpha
            qd += raw
            self._qj_prev[:] = r.joint_q
            self._tick_prev = r.joint_tick
        return qd

    def _kinematics(self, r: SensorReadings, omega: np.ndarray) -> None:
        """Nominal-model kinematics with the base at the origin and the estimated attitude."""
        q, v = self._q, self._v
        q[3:7] = self.quat
        q[7:] = r.joint_q
        v[3:6] = omega
        v[6:] = self.meas.v[6:]
        pin.centerOfMass(self.model, self.data, q, v, False)
        for fid in self.sole_ids:
            pin.updateFramePlacement(self.model, self.data, fid)

    def update(self, r: SensorReadings, tau: np.ndarray | None = None) -> Measurement:
        """One tick: the estimate from the readings of this tick.

        Args:
            r: The readings (delayed, noisy, as the device gets them).
            tau: (12,) the torques the controller commanded last [N m] (reported as is).
        """
        cfg, dt, v = self.cfg, self.dt, self.v_world
        if r.t == self.meas.t:
            return self.meas  # this tick's estimate exists
        self._joint_rates(r)
        gx, gy, gz = r.gyro.tolist()
        bx, by, bz = self.bias
        cx, cy, cz = self._w_corr
        wx, wy, wz = gx - bx, gy - by, gz - bz
        _integrate(self.quat, wx + cx, wy + cy, wz + cz, dt)
        R = _rot(*self.quat)
        fx, fy, fz = r.accel.tolist()  # specific force to the world, less gravity
        v[0] += dt * (R[0] * fx + R[1] * fy + R[2] * fz)
        v[1] += dt * (R[3] * fx + R[4] * fy + R[5] * fz)
        v[2] += dt * (R[6] * fx + R[7] * fy + R[8] * fz - GRAVITY)
        omega = self.meas.v[3:6]
        omega[:] = (wx, wy, wz)
        self._kinematics(r, omega)
        fl, fr = r.sole_force.tolist()
        wl, wr = max(fl - self._f_contact, 0.0), max(fr - self._f_contact, 0.0)
        total = wl + wr
        (plx, ply, plz), (prx, pry, prz) = (M.translation.tolist() for M in self._oMf)
        if total > 0.0:
            # Loaded soles are at rest: the pelvis moves opposite to their kinematic velocity.
            vl = pin.getFrameVelocity(self.model, self.data, self.sole_ids[0], LWA).linear
            vr = pin.getFrameVelocity(self.model, self.data, self.sole_ids[1], LWA).linear
            al, ar = wl / total, wr / total
            (vlx, vly, vlz), (vrx, vry, vrz) = vl.tolist(), vr.tolist()
            nux = -(al * vlx + ar * vrx) - v[0]  # kinematics minus the IMU integral
            nuy = -(al * vly + ar * vry) - v[1]
            nuz = -(al * vlz + ar * vrz) - v[2]
            kv = dt * cfg.velocity_gain
            v[:] = (v[0] + kv * nux, v[1] + kv * nuy, v[2] + kv * nuz)
            (alx, aly, alz), (arx, ary, arz) = self.anchors.tolist()
            self.p[:] = (al * (alx - plx) + ar * (arx - prx), al * (aly - ply) + ar * (ary - pry),
                         al * (alz - plz) + ar * (arz - prz))
            # Tilt correction k (e_z x nu), world -> pelvis frame; its integral feeds the bias.
            ex, ey = -cfg.tilt_gain * nuy, cfg.tilt_gain * nux
            cx, cy, cz = (R[0] * ex + R[3] * ey, R[1] * ex + R[4] * ey, R[2] * ex + R[5] * ey)
            self._w_corr = (cx, cy, cz)
            kb = dt * cfg.bias_gain
            self.bias[:] = (bx - kb * cx, by - kb * cy, bz - kb * cz)
        else:  # no contact: dead reckoning on the IMU
            self._w_corr = (0.0, 0.0, 0.0)
            self.p[:] = (self.p[0] + dt * v[0], self.p[1] + dt * v[1], self.p[2] + dt * v[2])
        px, py, pz = self.p
        if wl <= 0.0:  # unloaded: the anchor follows the kinematics
            self.anchors[0] = (plx + px, ply + py, plz + pz)
        if wr <= 0.0:
            self.anchors[1] = (prx + px, pry + py, prz + pz)
        self._fill(r, tau, R)
        return self.meas

    def _fill(self, r: SensorReadings, tau, R=None) -> None:
        # Hot path: plain floats, one assignment per field.
        m = self.meas
        m.t = r.t
        R = R if R is not None else _rot(*self.quat)
        px, py, pz = self.p
        m.q[0:7] = (px, py, pz, *self.quat)
        m.q[7:] = r.joint_q
        vx, vy, vz = self.v_world  # pelvis frame: R^T v
        m.v[0:3] = (R[0] * vx + R[3] * vy + R[6] * vz, R[1] * vx + R[4] * vy + R[7] * vz,
                    R[2] * vx + R[5] * vy + R[8] * vz)
        if tau is not None:
            m.joint_tau[:] = tau
        fl, fr = r.sole_force.tolist()
        (xl, yl), (xr, yr) = r.sole_cop.tolist()
        sole_l, sole_r = self._oMf
        m.sole_rot[0] = sole_l.rotation
        m.sole_rot[1] = sole_r.rotation
        (ax, ay, az), (bx, by, bz) = sole_l.translation.tolist(), sole_r.translation.tolist()
        ax, ay, az, bx, by, bz = ax + px, ay + py, az + pz, bx + px, by + py, bz + pz
        m.sole_pos[:] = ((ax, ay, az), (bx, by, bz))
        (l00, l01, _), (l10, l11, _), _ = m.sole_rot[0].tolist()
        (r00, r01, _), (r10, r11, _), _ = m.sole_rot[1].tolist()
        clx, cly = ax + l00 * xl + l01 * yl, ay + l10 * xl + l11 * yl  # CoPs on the soles
        crx, cry = bx + r00 * xr + r01 * yr, by + r10 * xr + r11 * yr
        m.sole_cop[:] = ((clx, cly), (crx, cry))
        m.sole_normal[:] = (fl, fr)
        m.sole_force[:, 2] = (fl, fr)  # the soles measure the normal force only
        cx, cy, cz = self._com.tolist()
        m.com[:] = (cx + px, cy + py, cz + pz)
        if fl + fr > MIN_FORCE:
            m.cop[:] = ((fl * clx + fr * crx) / (fl + fr), (fl * cly + fr * cry) / (fl + fr))
        else:
            m.cop[:] = (cx + px, cy + py)
        m.refresh_relative()
