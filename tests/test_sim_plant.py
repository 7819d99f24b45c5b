"""The MuJoCo plant: contact settings hold a stand, measurements and their conventions."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from core.errors import ConfigError, DataError
from sim import anthropometry as anth
from sim.contact import SoleContacts
from sim.convert import mj_to_pin_q
from sim.model import build_model
from sim.plant import Plant, PlantOptions, PushSchedule, SensorNoise
from sim.profile import list_profiles, load_profile


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return build_model(load_profile("default"), cache_dir=tmp_path_factory.mktemp("models"))


class StandPD:
    """Joint PD on q_stand plus a contact-consistent static gravity feedforward."""

    def __init__(self, model, kp=2000.0, kd=50.0):
        pm, data, q0 = model.pin_model, model.pin_model.createData(), model.q_stand
        g = pin.computeGeneralizedGravity(pm, data, q0)
        pin.computeJointJacobians(pm, data, q0)
        pin.updateFramePlacements(pm, data)
        J = np.vstack(
            [pin.getFrameJacobian(pm, data, pm.getFrameId(s), pin.LOCAL) for s in model.sole_sites]
        )
        f = np.linalg.lstsq(J[:, :6].T, g[:6], rcond=None)[0]  # sole wrenches carrying g
        self.tau_ff = g[6:] - J[:, 6:].T @ f
        self.q0, self.kp, self.kd = q0[7:].copy(), kp, kd

    def __call__(self, meas):
        return self.tau_ff + self.kp * (self.q0 - meas.joint_q) - self.kd * meas.joint_qd


def run(plant, ctrl, seconds):
    for _ in range(round(seconds / plant.options.timestep)):
        plant.step(ctrl(plant.measure()))
    return plant.ground_truth()


@pytest.mark.parametrize("name", list_profiles())
def test_stands_still_for_5_s(name, tmp_path):
    model = build_model(load_profile(name), cache_dir=tmp_path)
    plant = Plant(model)
    start = plant.ground_truth()
    com0, soles0 = start.com.copy(), start.sole_pos.copy()
    end = run(plant, StandPD(model), 5.0)
    assert end.t == pytest.approx(5.0, abs=1e-9)
    assert np.linalg.norm(end.com - com0) < 2e-3
    assert np.abs(end.sole_pos - soles0).max() < 1e-3  # no sliding, no sinking
    assert end.sole_normal.sum() == pytest.approx(model.weight, rel=2e-3)
    assert end.sole_normal[0] == pytest.approx(end.sole_normal[1], rel=1e-3)
    np.testing.assert_allclose(end.cop, end.com[:2], atol=1e-3)  # static: CoP under CoM
    assert np.abs(end.v).max() < 1e-2


def test_measurement_conventions(model):
    plant = Plant(model)
    rng = np.random.default_rng(5)
    q = model.q_stand.copy()
    q[2] += 0.3  # in the air
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.2, 0.4))
    q[3:7] = quat.coeffs()
    v = rng.normal(0, 0.5, 18)
    plant.reset(q, v)
    meas = plant.measure()
    np.testing.assert_allclose(meas.q, q, atol=1e-15)
    np.testing.assert_allclose(meas.v, v, atol=1e-14)
    np.testing.assert_array_equal(meas.q, mj_to_pin_q(plant.data.qpos))
    assert meas.sole_normal.tolist() == [0.0, 0.0] and not meas.in_contact
    pm = model.pin_model
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q)
    com = pin.centerOfMass(pm, data, q)
    np.testing.assert_allclose(meas.com, com, atol=1e-13)
    for s, site in enumerate(model.sole_sites):
        placement = data.oMf[pm.getFrameId(site)]
        np.testing.assert_allclose(meas.sole_pos[s], placement.translation, atol=1e-13)
        np.testing.assert_allclose(meas.sole_rot[s], placement.rotation, atol=1e-13)
    np.testing.assert_allclose(meas.eta, np.r_[com - meas.sole_pos[0], com - meas.sole_pos[1]])
    np.testing.assert_allclose(meas.cop, com[:2])  # in flight the CoP falls back to the CoM
    assert meas.joint_q.base is meas.q or np.shares_memory(meas.joint_q, meas.q)


def test_sole_wrenches_match_mj_contact_force(model):
    plant = Plant(model, pushes=PushSchedule.impulse(0.0, (20.0, 15.0, 0.0), duration=10.0))
    run(plant, StandPD(model), 0.5)
    m, d = plant.mj_model, plant.data
    mujoco.mj_forward(m, d)  # contacts and constraint forces of one state
    contacts = SoleContacts(m, ("l_sole_geom", "r_sole_geom"))
    contacts.read(d, d.site_xpos[[m.site("l_sole").id, m.site("r_sole").id], :2])
    ref_f, ref_m = np.zeros((2, 3)), np.zeros((2, 2))
    f6 = np.zeros(6)
    sole = {m.geom("l_sole_geom").id: 0, m.geom("r_sole_geom").id: 1}
    for i in range(d.ncon):  # the reference: MuJoCo's own per-contact call
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        fw = c.frame.reshape(3, 3).T @ f6[:3]
        s = sole.get(c.geom[1], sole.get(c.geom[0]))
        fw = fw if c.geom[1] in sole else -fw
        ref_f[s] += fw
        ref_m[s] += fw[2] * c.pos[:2]
    np.testing.assert_allclose(contacts.force, ref_f, atol=1e-9)
    # the reference averages contact points at mid-penetration (< 1 mm below the floor)
    np.testing.assert_allclose(contacts.cop, ref_m / ref_f[:, 2:3], atol=2e-5)
    assert d.ncon == 8 and np.all(contacts.normal > 100.0)


def test_push_moves_the_cop_as_statics_predict(model):
    push = (30.0, 0.0, 0.0)
    plant = Plant(model, pushes=PushSchedule.impulse(0.0, push, duration=100.0))
    ctrl = StandPD(model, kp=3000.0, kd=80.0)
    torso = plant.mj_model.body("torso").id
    run(plant, ctrl, 2.0)
    cop, predicted, fx = [], [], []
    for _ in range(2000):  # average over the lightly damped fore-aft sway (~0.8 s period)
        plant.step(ctrl(plant.measure()))
        s = plant.ground_truth()
        # moments about the CoP: W (x_com - x_cop) + z_push F_x = 0 (push at the torso CoM)
        predicted.append(s.com[0] + plant.data.xipos[torso, 2] * push[0] / model.weight)
        cop.append(s.cop[0])
        fx.append(s.sole_force[:, 0].sum())
    np.testing.assert_array_equal(s.push, push)
    assert np.mean(cop) == pytest.approx(np.mean(predicted), abs=1e-3)
    assert np.mean(cop) - s.com[0] > 0.02
    assert np.mean(fx) == pytest.approx(-push[0], abs=2.0)  # the ground holds the push


def test_removing_the_pushes_stops_the_force(model):
    plant = Plant(model, pushes=PushSchedule.impulse(0.0, (0.0, 40.0, 0.0), duration=5.0))
    plant.step(np.zeros(12))
    assert plant.measure().push[1] == 40.0
    plant.pushes = None
    plant.step(np.zeros(12))
    assert plant.measure().push.tolist() == [0.0, 0.0, 0.0]
    assert not plant.data.xfrc_applied.any()


def test_paper_push_schedule():
    sched = PushSchedule.paper(start=1.0)
    assert sched.force(0.99).tolist() == [0.0, 0.0, 0.0]
    assert sched.force(1.0).tolist() == [-5.0, 0.0, 0.0]
    assert sched.force(3.99)[0] == -5.0 and sched.force(4.0)[0] == -8.0
    assert sched.force(10.5)[0] == -14.0
    imp = PushSchedule.impulse(2.0, (0.0, 100.0, 0.0), duration=0.1)
    assert imp.force(2.05)[1] == 100.0 and imp.force(2.1)[1] == 0.0
    assert imp.pushes[0].impulse == pytest.approx(10.0)


def test_torque_limit_and_bad_torques(model):
    plant = Plant(model, PlantOptions(torque_limit=50.0))
    tau = np.linspace(-200, 200, 12)
    plant.step(tau)
    np.testing.assert_array_equal(plant.measure().joint_tau, np.clip(tau, -50, 50))
    np.testing.assert_array_equal(plant.data.ctrl, np.clip(tau, -50, 50))
    tau[3] = np.nan
    with pytest.raises(DataError, match="12 finite values"):
        plant.step(tau)
    with pytest.raises(DataError):
        plant.step(np.zeros(11))
    free = Plant(model)
    free.step(np.full(12, 500.0))
    assert free.measure().joint_tau[0] == 500.0


def test_measurement_delay(model):
    plant = Plant(model, PlantOptions(delay=0.005))
    ctrl = StandPD(model)
    history = []
    for _ in range(30):
        plant.step(ctrl(plant.ground_truth()) + 30.0)
        history.append(plant.ground_truth().q.copy())
    seen = plant.measure()
    assert seen.t == pytest.approx(plant.time - 0.005, abs=1e-12)
    np.testing.assert_array_equal(seen.q, history[-6])
    assert not np.array_equal(seen.q, plant.ground_truth().q)


def test_sensor_noise_is_seeded_and_leaves_truth_alone(model):
    opts = PlantOptions(noise=SensorNoise(joint_pos=0.01, force=5.0), seed=3)
    a, b = Plant(model, opts), Plant(model, opts)
    errs = []
    for _ in range(200):
        ma, mb = a.measure(), b.measure()
        np.testing.assert_array_equal(ma.q, mb.q)
        errs.append(ma.joint_q - a.ground_truth().joint_q)
        a.step(np.zeros(12))
        b.step(np.zeros(12))
    errs = np.array(errs)
    assert 0.009 < errs.std() < 0.011 and abs(errs.mean()) < 1e-3
    truth = a.ground_truth()
    np.testing.assert_array_equal(truth.q, mj_to_pin_q(a.data.qpos))
    assert a.measure() is not truth


def test_user_motion_moves_the_hat_not_the_shared_model(model):
    amp = (0.02, 0.0, 0.0)
    plant = Plant(model, PlantOptions(user_motion_amplitude=amp, user_motion_frequency=1.0))
    torso = model.mj_model.body("torso").id
    ipos0 = model.mj_model.body_ipos[torso].copy()
    for _ in range(250):
        plant.step(np.zeros(12))
    hat = anth.MASS_HAT * model.profile.mass
    shift = plant.mj_model.body_ipos[torso] - ipos0
    m_torso = model.mj_model.body_mass[torso]
    expected = np.sin(2 * np.pi * 1.0 * 0.25) * np.array(amp) * hat / m_torso
    np.testing.assert_allclose(shift, expected, atol=1e-12)
    np.testing.assert_array_equal(model.mj_model.body_ipos[torso], ipos0)  # untouched


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"timestep": 0.0}, "timestep"),
        ({"delay": -0.1}, "delay"),
        ({"torque_limit": -5.0}, "torque_limit"),
        ({"torque_limit": (1.0, 2.0)}, "torque_limit"),
        ({"user_motion_amplitude": (0.5, 0.0, 0.0)}, "user_motion_amplitude"),
        ({"noise": SensorNoise(cop=-1.0)}, "noise.cop"),
    ],
)
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as err:
        PlantOptions(**kwargs)
    assert err.value.field == field


def test_user_motion_needs_a_user(tmp_path):
    empty = build_model(load_profile("subject174_payload20"), cache_dir=tmp_path)
    with pytest.raises(ConfigError, match="no user inside"):
        Plant(empty, PlantOptions(user_motion_amplitude=(0.01, 0.0, 0.0)))


def test_timestep_option_copies_the_model(model):
    plant = Plant(model, PlantOptions(timestep=0.002))
    assert plant.mj_model.opt.timestep == 0.002 and model.mj_model.opt.timestep == 0.001
    plant.step(np.zeros(12))
    assert plant.time == pytest.approx(0.002)
    assert Plant(model).mj_model is model.mj_model  # no copy when nothing changes


def test_bad_pushes():
    from sim.push import Push, Staircase

    with pytest.raises(ConfigError, match="duration > 0"):
        Push(0.0, 0.0, (1.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="3 finite numbers"):
        Push(0.0, 1.0, (1.0, float("nan"), 0.0))
    with pytest.raises(ConfigError, match="period must be > 0"):
        Staircase(0.0, 5.0, 3.0, 0.0)
    with pytest.raises(ConfigError, match="must not be zero"):
        Staircase(0.0, 5.0, 3.0, 3.0, (0.0, 0.0, 0.0))
    assert Staircase(0.0, 5.0, 3.0, 3.0, (0.0, -2.0, 0.0)).direction == (0.0, -1.0, 0.0)
