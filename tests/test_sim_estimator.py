"""The device's state estimator against the plant's ground truth on recorded walks.

Bounds stated (default profile, nominal plant, realistic sensors, 4 s: the initial double
support, the half step and one full step at 0.12 m; measured at the commit that added them:
tilt p99 8.6 mrad, velocity p99 0.15 m/s, eta p99 7.4 mm, mu median 6.5 mm):

* pelvis roll/pitch error p99 < 12 mrad: the accelerometer bias (this seed: 2.7 mrad of
  tilt, unobservable) plus the soles rocking while the weight shifts in the first double
  support (their kinematics then are not at rest: up to 0.2 m/s, which the ideal
  controller's walk shows too, at a third of it);
* pelvis velocity error p99 < 0.2 m/s (world frame), for the same reason;
* CoM relative to each sole (eta) error p99 < 10 mm; CoP relative to each sole (mu)
  error median < 1 cm (the soles' 2-3 ms latency shows at the transitions);
* joint angle error < 4 counts + 1.1 ms of motion (the encoders' 1 ms latency).

With exact sensors on a rigid plant (no hip flexibility, which the estimator's rigid model
does not know) the estimate is the truth to the filters' lag (tilt p99 < 5 mrad, eta
< 5 mm; measured 3.7 mrad and 3.1 mm), and the CoM is always the nominal model's, never the
plant's.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from sim.actuation_options import ActuationOptions, ContactOptions
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.model import build_model
from sim.plant_presets import realistic_options
from sim.profile import load_profile
from sim.randomize import ModelRandomization
from sim.sensor_specs import ImuSpec, SensingConfig


@pytest.fixture(scope="module")
def nominal():
    return build_model(load_profile("default"))


def _record(plant_model, controller_model, sensing, seconds, start=True, rigid=False):
    """``rigid``: without the actuation and contact realism (a rigid, stiff plant: the
    estimator's own model, so that only its filters stand between it and the truth)."""
    mechanics = {"actuation": ActuationOptions(), "contact": ContactOptions()} if rigid else {}
    exo = SimulatedExoskeleton(plant_model, controller_model=controller_model,
                               config=ExoConfig(step_length=0.12),
                               plant_options=realistic_options(sensing=sensing, **mechanics))
    if start:
        exo.command("start")
    rows = []
    for _ in range(round(seconds / exo.dt)):
        s = exo.tick()
        assert s.mode != "fallen"
        t, e = exo.plant.ground_truth(), exo._meas
        Rt = pin.Quaternion(t.q[3:7]).toRotationMatrix()
        Re = pin.Quaternion(e.q[3:7]).toRotationMatrix()
        rt, re = pin.rpy.matrixToRpy(Rt), pin.rpy.matrixToRpy(Re)
        rows.append({
            "tilt": np.abs(re[:2] - rt[:2]).max(), "yaw": re[2] - rt[2],
            "v": np.abs(Re @ e.v[:3] - Rt @ t.v[:3]).max(),
            "qj": np.abs(e.q[7:] - t.q[7:]).max(), "qd_true": np.abs(t.v[6:]).max(),
            "eta": np.abs(e.eta - t.eta).max(), "mu": np.abs(e.mu - t.mu).max(),
            "loaded": t.sole_normal.sum() > 0.5 * exo.model.weight,
        })
    return exo, {k: np.array([r[k] for r in rows]) for k in rows[0]}


def test_estimator_errors_are_bounded_on_a_walk_with_realistic_sensors(nominal):
    exo, r = _record(nominal, nominal, SensingConfig(), 4.0)
    assert exo.ctl.step_index == 2  # it walked: the half step and a full step
    print({k: float(np.percentile(r[k], 99)) for k in ("tilt", "v", "eta", "mu", "qj")},
          "mu median", float(np.median(r["mu"][r["loaded"]])))
    assert np.percentile(r["tilt"], 99) < 12e-3
    assert np.percentile(r["v"], 99) < 0.2
    assert np.percentile(r["eta"], 99) < 10e-3
    assert np.median(r["mu"][r["loaded"]]) < 0.01
    lsb = 2 * math.pi / 2**17
    assert np.all(r["qj"] <= 4 * lsb + 0.0011 * r["qd_true"] + 1e-3)


def test_exact_sensors_give_the_truth_up_to_the_filters(nominal):
    _, r = _record(nominal, nominal, SensingConfig.perfect(), 2.0, rigid=True)
    print({k: float(np.percentile(r[k], 99)) for k in ("tilt", "v", "eta", "mu")})
    assert r["qj"].max() == 0.0
    assert np.percentile(r["tilt"], 99) < 5e-3
    assert np.abs(r["yaw"]).max() < 1e-3
    assert np.percentile(r["eta"], 99) < 5e-3


def test_the_com_is_the_nominal_models_never_the_plants(nominal):
    plant_model = build_model(load_profile("default"), ModelRandomization(3))
    exo, _ = _record(plant_model, nominal, SensingConfig.perfect(), 0.2, start=False)
    e, t = exo._meas, exo.plant.ground_truth()
    model_com = pin.centerOfMass(nominal.pin_model, nominal.pin_model.createData(), e.q)
    assert np.allclose(e.com, model_com, atol=1e-12)
    assert np.abs(e.com - t.com).max() > 2e-3  # the randomized plant's CoM is elsewhere


def test_a_gyro_bias_is_corrected_in_tilt_and_drifts_in_yaw(nominal):
    zero = {f: 0.0 for f in ImuSpec.__dataclass_fields__}
    sensing = SensingConfig.perfect(imu=ImuSpec(**{**zero, "gyro_bias": 0.02}))
    exo, r = _record(nominal, nominal, sensing, 6.0, start=False)
    bias = exo.plant.sensors.imu_bias[:3]
    b_xy = np.abs(bias[:2]).max()
    assert b_xy > 2e-3  # the draw (seed 0) is large enough to see
    # Integrated alone the bias would tilt the estimate by |b| t (here 6 |b| at the end);
    # the velocity-aided loop holds it near |b| x 2 s and the bias estimate then removes it.
    assert r["tilt"].max() < 2.5 * b_xy
    assert r["tilt"][-500:].max() < 1.5 * b_xy
    assert r["tilt"][-1] < r["tilt"][-500]  # and falling
    # Yaw is not observable: it drifts at the z bias (the paper's "IMU drifting").
    assert r["yaw"][-1] == pytest.approx(bias[2] * 6.0, rel=0.05)
