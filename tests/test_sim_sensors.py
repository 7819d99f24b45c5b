"""The device's sensors: delays and jitter exact on a synthetic signal, and each element
switched on alone changes the readings as its model says (checked against the plant's state
and MuJoCo's own accelerations)."""

import math

import numpy as np
import pytest

from core.errors import ConfigError
from sim.model import build_model
from sim.plant import Plant
from sim.plant_options import PlantOptions
from sim.profile import load_profile
from sim.sensor_specs import EncoderSpec, ImuSpec, SensingConfig, SoleSensorSpec
from sim.sensors import DelayLine

DT = 0.001


# ---------------------------------------------------------------- delay lines (synthetic)
def test_delay_line_returns_the_sample_exactly_delay_ticks_old():
    line = DelayLine(2, delay=5, jitter=0, rng=np.random.default_rng(0))
    line.reset(np.array([0.0, 0.0]))
    for k in range(1, 40):
        line.push(np.array([k, -2.0 * k]))
        out = line.read()
        expected = max(k - 5, 0)
        assert out.tolist() == [expected, -2.0 * expected]
        assert line.sample_tick == expected


def test_delay_line_jitter_is_the_drawn_age_and_never_goes_back_in_time():
    seed, delay, jitter = 7, 2, 3
    line = DelayLine(1, delay, jitter, rng=np.random.default_rng(seed))
    line.reset(np.zeros(1))
    # The same draws from an independent generator: age = delay + floor(u * (jitter + 1)).
    u = np.random.default_rng(seed).random(1024)
    last, ages = 0, []
    for k in range(1, 500):
        line.push(np.array([float(k)]))
        value = line.read()[0]
        age = delay + int(u[k - 1] * (jitter + 1))
        expected = max(k - age, last, 0)  # the receiver keeps the newest sample it has
        assert value == expected == line.sample_tick
        if k > delay + jitter:  # (before, the history holds the reset sample)
            assert k - delay - jitter <= value <= k - delay
            ages.append(k - value)
        last = expected
    assert set(ages) == {2, 3, 4, 5}  # every age of the range occurs


# ---------------------------------------------------------------- sensors on the plant
@pytest.fixture(scope="module")
def model():
    return build_model(load_profile("default"))


def _hold_torques(model):
    import pinocchio as pin

    pm, data, q0 = model.pin_model, model.pin_model.createData(), model.q_stand
    g = pin.computeGeneralizedGravity(pm, data, q0)
    pin.computeJointJacobians(pm, data, q0)
    pin.updateFramePlacements(pm, data)
    J = np.vstack([pin.getFrameJacobian(pm, data, pm.getFrameId(s), pin.LOCAL)
                   for s in model.sole_sites])
    f = np.linalg.lstsq(J[:, :6].T, g[:6], rcond=None)[0]
    return g[6:] - J[:, 6:].T @ f


def _run(model, sensing, n=300, torque=None, **options):
    """Steps a plant under a static hold (plus ``torque``), recording truth and readings."""
    plant = Plant(model, PlantOptions(sensing=sensing, seed=5, **options))
    tau = _hold_torques(model) + (0.0 if torque is None else torque)
    rec = {k: [] for k in ("q", "w", "v", "R", "qacc", "F", "cop", "r_q", "r_w", "r_a",
                           "r_F", "r_cop", "r_ticks")}
    for k in range(n):
        v_before = plant.data.qvel[:3].copy()
        plant.step(tau * (1.0 + 0.2 * math.sin(0.05 * k)))  # some motion
        d, tr = plant.data, plant.ground_truth()
        r = plant.sense()
        rec["q"].append(d.qpos[plant.joint_qpos_index].copy())
        rec["w"].append(d.qvel[3:6].copy())
        rec["v"].append((d.qvel[:3] - v_before) / DT)
        rec["qacc"].append(d.qacc[:3].copy())
        rec["R"].append(d.xmat[plant._pelvis].reshape(3, 3).copy())
        rec["F"].append(tr.sole_normal.copy())
        rel = tr.sole_cop - tr.sole_pos[:, :2]  # world offsets -> sole frames
        rec["cop"].append(np.array([tr.sole_rot[i][:2, :2].T @ rel[i] for i in (0, 1)]))
        rec["r_q"].append(r.joint_q.copy())
        rec["r_w"].append(r.gyro.copy())
        rec["r_a"].append(r.accel.copy())
        rec["r_F"].append(r.sole_force.copy())
        rec["r_cop"].append(r.sole_cop.copy())
        rec["r_ticks"].append((r.joint_tick, r.imu_tick, r.sole_tick))
    return plant, {k: np.asarray(v) for k, v in rec.items()}


def test_perfect_sensors_read_the_plant_exactly(model):
    _, r = _run(model, SensingConfig.perfect(), n=200)
    assert np.array_equal(r["r_q"], r["q"])
    assert np.array_equal(r["r_w"], r["w"])
    # Specific force = R^T (a + g e_z), a the velocity change of the step; MuJoCo's own
    # acceleration of the pre-step state agrees to about 1 % (implicit damping).
    spec = np.einsum("kji,kj->ki", r["R"], r["v"] + [0.0, 0.0, 9.81])
    assert np.allclose(r["r_a"], spec, atol=1e-9)
    spec_mj = np.einsum("kji,kj->ki", r["R"], r["qacc"] + [0.0, 0.0, 9.81])
    assert np.abs(r["r_a"] - spec_mj).max() < 0.02 * 9.81
    assert np.allclose(r["r_F"], r["F"], atol=1e-9)
    loaded = r["F"] > 50.0
    assert loaded.all()  # standing on both soles
    assert np.allclose(r["r_cop"][loaded], r["cop"][loaded], atol=1e-12)


def test_encoder_quantisation_alone_rounds_to_whole_counts(model):
    enc = EncoderSpec(resolution_bits=12, noise=0.0, delay=0.0)
    _, r = _run(model, SensingConfig.perfect(encoders=enc), n=100)
    lsb = 2 * math.pi / 4096
    counts = r["r_q"] / lsb
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.abs(r["r_q"] - r["q"]).max() <= lsb / 2 + 1e-12
    assert np.array_equal(r["r_q"], np.round(r["q"] / lsb) * lsb)


def test_encoder_noise_alone_has_its_standard_deviation(model):
    enc = EncoderSpec(resolution_bits=0, noise=1e-3, delay=0.0)
    _, r = _run(model, SensingConfig.perfect(encoders=enc), n=400)
    err = r["r_q"] - r["q"]
    assert abs(err.std() / 1e-3 - 1.0) < 0.05  # 4800 draws: 1 % standard error
    assert abs(err.mean()) < 1e-4


@pytest.mark.parametrize("which", ["encoders", "imu", "soles"])
def test_each_sensor_delay_alone_shifts_its_readings_by_whole_ticks(model, which):
    specs = {"encoders": EncoderSpec(resolution_bits=0, noise=0.0, delay=0.003),
             "imu": ImuSpec(**{**{f: 0.0 for f in ImuSpec.__dataclass_fields__},
                               "delay": 0.004}),
             "soles": SoleSensorSpec(cell_noise=0.0, delay=0.002, jitter=0.0)}
    _, r = _run(model, SensingConfig.perfect(**{which: specs[which]}), n=120)
    d = {"encoders": 3, "imu": 4, "soles": 2}[which]
    got, truth = {"encoders": (r["r_q"], r["q"]), "imu": (r["r_w"], r["w"]),
                  "soles": (r["r_F"], r["F"])}[which]
    # (the soles' force is the sum of the cells' split: equal to rounding)
    assert np.allclose(got[d:], truth[:-d], rtol=0, atol=1e-9)
    assert not np.allclose(got[:-d], truth[:-d], rtol=0, atol=1e-9)  # it moved
    col = ("encoders", "imu", "soles").index(which)
    assert np.array_equal(r["r_ticks"][:, col], (np.arange(1, 121) - d).clip(0))
    others = [c for c in range(3) if c != col]
    assert np.array_equal(r["r_ticks"][:, others], np.tile(np.arange(1, 121), (2, 1)).T)


def test_added_measurement_delay_delays_every_sensor(model):
    _, r = _run(model, SensingConfig.perfect(), n=60, delay=0.005)
    assert np.array_equal(r["r_ticks"], np.tile(np.arange(1, 61) - 5, (3, 1)).T.clip(0))
    assert np.array_equal(r["r_q"][5:], r["q"][:-5])


def test_gyro_bias_and_noise_alone(model):
    zero = {f: 0.0 for f in ImuSpec.__dataclass_fields__}
    plant, r = _run(model, SensingConfig.perfect(imu=ImuSpec(**{**zero, "gyro_bias": 0.01})),
                    n=100)
    err = r["r_w"] - r["w"]
    assert np.allclose(err, plant.sensors.imu_bias[:3], atol=1e-15)  # constant per axis
    assert np.abs(plant.sensors.imu_bias[:3]).max() > 1e-4  # drawn from N(0, 0.01)
    spec = np.einsum("kji,kj->ki", r["R"], r["v"] + [0.0, 0.0, 9.81])
    assert np.allclose(r["r_a"], spec, atol=1e-9)  # the accelerometer is untouched
    density = 0.014 * math.pi / 180
    _, r = _run(model, SensingConfig.perfect(imu=ImuSpec(**{**zero,
                                                           "gyro_noise_density": density})),
                n=500)
    err = r["r_w"] - r["w"]
    assert abs(err.std() / (density / math.sqrt(DT)) - 1.0) < 0.06  # 1500 draws
    assert abs(err.mean()) < 3e-4


def test_accelerometer_bias_alone_is_a_constant_offset(model):
    zero = {f: 0.0 for f in ImuSpec.__dataclass_fields__}
    plant, r = _run(model, SensingConfig.perfect(imu=ImuSpec(**{**zero, "accel_bias": 0.05})),
                    n=50)
    spec = np.einsum("kji,kj->ki", r["R"], r["v"] + [0.0, 0.0, 9.81])
    assert np.allclose(r["r_a"] - spec, plant.sensors.imu_bias[3:], atol=1e-9)


def test_load_cell_noise_alone_adds_noise_to_force_and_cop(model):
    sigma = 2.0
    plant, r = _run(model, SensingConfig.perfect(soles=SoleSensorSpec(cell_noise=sigma,
                                                                      delay=0.0, jitter=0.0)),
                    n=400)
    err_f = r["r_F"] - r["F"]
    assert abs(err_f.std() / (2.0 * sigma) - 1.0) < 0.06  # four cells: sigma * sqrt(4)
    # CoP x error: sum_i (a sx_i - x) n_i / F to first order (x the true CoP, sx_i = +-1),
    # standard deviation 2 sigma sqrt(a^2 + x^2) / F.
    a = 0.5 * model.sole_size[0] - 0.02
    loaded = r["F"] > 300.0
    assert loaded.mean() > 0.9
    err_x = (r["r_cop"][:, :, 0] - r["cop"][:, :, 0])[loaded]
    x = r["cop"][:, :, 0][loaded]
    expected = 2.0 * sigma * np.sqrt(a * a + x * x) / r["F"][loaded]
    assert abs((err_x / expected).std() - 1.0) < 0.06
    assert plant.sensors.cell_xy.shape == (4, 2)


def test_ideal_plant_has_no_sensors_and_sense_says_so(model):
    plant = Plant(model)
    assert plant.sensors is None
    with pytest.raises(ConfigError, match="no sensor models"):
        plant.sense()


def test_sense_is_read_once_per_tick(model):
    plant = Plant(model, PlantOptions(sensing=SensingConfig()))
    plant.step(_hold_torques(model))
    first = plant.sense().joint_q.copy()
    assert np.array_equal(plant.sense().joint_q, first)


def test_bad_sensor_specs_are_refused():
    with pytest.raises(ConfigError, match="resolution_bits"):
        EncoderSpec(resolution_bits=40)
    with pytest.raises(ConfigError, match="noise"):
        EncoderSpec(noise=-1.0)
    with pytest.raises(ConfigError, match="not a sensor latency"):
        ImuSpec(delay=0.2)
    with pytest.raises(ConfigError, match="SensingConfig"):
        PlantOptions(sensing="realistic")
