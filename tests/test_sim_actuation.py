"""Actuation and contact realism: each element switched on alone does what its model says.

The references are independent of the code under test: closed-form step responses, the
torque-speed curve written as a piecewise-linear interpolation, Pinocchio's articulated-body
algorithm for the friction torques, contact forces summed from ``mj_contactForce`` for the
ground friction, a free-falling box for the contact softness and the statics of a series
spring for the hip flexibility.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from core.errors import ConfigError
from sim.actuation import TorquePath, contact_solref
from sim.actuation_options import (
    GROUND_FRICTION,
    TORQUE_TIME_CONSTANT,
    ActuationOptions,
    ContactOptions,
    HipFlexibility,
    realistic_mechanics,
)
from sim.model import build_model
from sim.plant import Plant, PlantOptions
from sim.profile import load_profile
from tests.test_sim_plant import StandPD

DT = 0.001


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return build_model(load_profile("default"), cache_dir=tmp_path_factory.mktemp("models"))


def _in_the_air(plant: Plant, model, qd: np.ndarray | None = None) -> None:
    """No gravity, 1 m above the floor, at rest (or with joint rates ``qd``)."""
    plant.mj_model.opt.gravity[:] = 0.0
    q = model.q_stand.copy()
    q[2] += 1.0
    v = np.zeros(18)
    if qd is not None:
        v[6:] = qd
    plant.reset(q, v)


def test_torque_lag_step_response_has_its_time_constant(model):
    tc = 0.008
    plant = Plant(model, PlantOptions(actuation=ActuationOptions(torque_time_constant=tc)))
    _in_the_air(plant, model)
    step = np.linspace(-120.0, 150.0, 12)
    delivered = []
    for _ in range(40):
        plant.step(step)
        delivered.append(plant.measure().joint_tau.copy())
    k = np.arange(1, 41)[:, None]
    np.testing.assert_allclose(delivered, step * (1.0 - np.exp(-k * DT / tc)), rtol=1e-12)
    # 63.2 % of the step after one time constant (8 ticks), 95 % after three
    np.testing.assert_allclose(delivered[7], step * (1 - math.exp(-1)), rtol=1e-12)
    assert np.all(np.abs(delivered[23]) > 0.95 * np.abs(step))
    np.testing.assert_array_equal(plant.data.ctrl, delivered[-1])  # what MuJoCo applies
    plant.reset_standing()  # a reset starts the lag from zero torque
    plant.step(step)
    np.testing.assert_allclose(plant.measure().joint_tau, step * (1 - math.exp(-DT / tc)))


def _curve(qd: np.ndarray, tau: np.ndarray, peak, rated, top) -> np.ndarray:
    """The stated torque-speed curve, written independently: piecewise linear in |qd|."""
    motoring = np.interp(np.abs(qd), [0.0, rated, top], [1.0, 1.0, 0.0]) * peak
    limit = np.where(np.sign(tau) == np.sign(qd), motoring, peak)
    return np.sign(tau) * np.minimum(np.abs(tau), limit)


def test_torque_speed_envelope_clips_at_the_stated_curve(model):
    peak = np.tile([180.0, 350.0, 219.0, 219.0, 184.0, 82.0], 2)
    opts = ActuationOptions(peak_torque=tuple(peak[:6]), rated_speed=2.0, no_load_speed=5.0)
    path = TorquePath(opts, DT)
    rng = np.random.default_rng(2)
    out = np.zeros(12)
    for _ in range(200):
        qd = rng.uniform(-6.0, 6.0, 12)
        tau = rng.uniform(-500.0, 500.0, 12)
        path.apply(tau, qd, out)
        ref = _curve(qd, tau, peak, 2.0, 5.0)
        np.testing.assert_allclose(out, ref, atol=1e-12)
        np.testing.assert_array_equal(path.cut, np.abs(ref - tau) > 1e-9)  # the drives' report
        assert path.saturated == path.cut.any()
    path.apply(np.zeros(12), np.zeros(12), out)
    assert not path.saturated  # inside the envelope: nothing reported
    # in the plant: the joint speeds at the start of the tick set the limit
    plant = Plant(model, PlantOptions(actuation=opts))
    qd = np.array([0.0, 1.0, 3.0, 4.0, -4.5, 6.0, -1.0, -3.5, 2.0, 3.5, 0.5, -5.5])
    _in_the_air(plant, model, qd)
    tau = np.array([300.0, 400.0, 300.0, -300.0, -300.0, 100.0] * 2)
    plant.step(tau)
    np.testing.assert_allclose(plant.measure().joint_tau, _curve(qd, tau, peak, 2.0, 5.0),
                               atol=1e-12)


def _aba_joint_acc(model, q, v, tau_joints):
    pm = model.pin_model
    return pin.aba(pm, pm.createData(), q, v, np.r_[np.zeros(6), tau_joints])[6:]


def test_joint_friction_opposes_motion_with_the_stated_magnitude(model):
    fc, b = 6.0, 3.0
    opts = ActuationOptions(coulomb_friction=fc, viscous_friction=b)
    plant = Plant(model, PlantOptions(actuation=opts))
    qd = np.array([0.8, -0.5, 1.2, -1.5, 0.7, 0.4] * 2)
    _in_the_air(plant, model, qd)
    m, d = plant.mj_model, plant.data
    mujoco.mj_forward(m, d)
    meas = plant.measure()
    expected = _aba_joint_acc(model, meas.q, meas.v, -fc * np.sign(qd) - b * qd)
    np.testing.assert_allclose(d.qacc[6:], expected, rtol=1e-6, atol=1e-6)
    # without the option: only the model's 1 N m s/rad damping acts
    ideal = Plant(model)
    _in_the_air(ideal, model, qd)
    mujoco.mj_forward(ideal.mj_model, ideal.data)
    np.testing.assert_allclose(ideal.data.qacc[6:], _aba_joint_acc(model, meas.q, meas.v, -qd),
                               rtol=1e-6, atol=1e-6)


def test_coulomb_friction_sticks_below_its_torque_and_slides_above(model):
    fc, knee, t = 6.0, 3, 0.05
    friction = np.zeros(12)
    friction[knee] = fc  # on the knee alone: the other joints move freely (as in the ABA)
    plant = Plant(model, PlantOptions(actuation=ActuationOptions(
        coulomb_friction=tuple(friction), viscous_friction=0.0)))
    tau, moved = np.zeros(12), {}
    for applied in (0.5 * fc, 1.5 * fc):
        _in_the_air(plant, model)
        tau[knee] = applied
        for _ in range(round(t / DT)):
            plant.step(tau)
        moved[applied] = plant.measure().joint_q[knee] - model.q_stand[7 + knee]

    def travel(net_torque):  # from rest under a constant torque, 0.05 s: 0.5 a t^2
        net = np.zeros(12)
        net[knee] = net_torque
        return 0.5 * _aba_joint_acc(model, model.q_stand, np.zeros(18), net)[knee] * t * t

    assert moved[1.5 * fc] == pytest.approx(travel(0.5 * fc), rel=0.03)  # torque - friction
    # below the friction torque it sticks (a soft constraint: a slow creep)
    assert abs(moved[0.5 * fc]) < 0.03 * travel(0.5 * fc)


def _sole_box_slide(plant: Plant, push: float = 1.2) -> tuple[float, float]:
    """A sole-sized 80 kg box on the plant's floor with the plant's sole and floor contact
    parameters, pushed along x with ``push`` times its weight (at its CoM, 1 cm up: it
    slides without tipping). Returns the friction coefficient its acceleration implies,
    ``push - a / g``, and the mean tangential/normal contact force while sliding."""
    m = plant.mj_model
    sole, floor = m.geom("l_sole_geom").id, m.geom("floor").id

    def attrs(g):
        return " ".join(f'{k}="{" ".join(f"{v:.12g}" for v in arr)}"' for k, arr in (
            ("friction", m.geom_friction[g]), ("solref", m.geom_solref[g]),
            ("solimp", m.geom_solimp[g][:3])))

    xml = f"""<mujoco><option timestep="0.001" integrator="implicitfast" cone="elliptic"/>
      <worldbody><geom type="plane" size="0 0 1" {attrs(floor)}/>
      <body pos="0 0 0.01"><freejoint/><geom type="box" size="0.15 0.07 0.01" mass="80"
        {attrs(sole)}/></body></worldbody></mujoco>"""
    box = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(box)
    weight = 80.0 * 9.81
    f6, ratios, vx = np.zeros(6), [], []
    for k in range(400):
        d.xfrc_applied[1, 0] = push * weight * min(k / 50.0, 1.0)  # ramped in over 50 ms
        mujoco.mj_step(box, d)
        if k >= 150:
            vx.append(d.qvel[0])
            f_t = f_n = 0.0
            for i in range(d.ncon):
                mujoco.mj_contactForce(box, d, i, f6)
                f_n += f6[0]
                f_t += math.hypot(f6[1], f6[2])
            if f_n > 0.0:  # the sliding box rocks on its corners: some ticks are airborne
                ratios.append(f_t / f_n)
    accel = np.polyfit(np.arange(len(vx)) * 1e-3, vx, 1)[0]
    return push - accel / 9.81, float(np.mean(ratios))


def test_ground_friction_coefficient_seen_in_a_sliding_test(model):
    plant = Plant(model, PlantOptions(contact=ContactOptions(friction=0.7)))
    mu, ratio = _sole_box_slide(plant)
    assert mu == pytest.approx(0.7, rel=0.03)  # from the acceleration: F - mu W = m a
    assert ratio == pytest.approx(0.7, rel=0.01)  # sliding: on the friction cone
    mu, ratio = _sole_box_slide(Plant(model), push=1.5)  # the ideal plant's floor: 1.0
    assert mu == pytest.approx(1.0, rel=0.03) and ratio == pytest.approx(1.0, rel=0.01)


def _drop_box(mass, stiffness, zeta, v0=0.2):
    tc, zeta = contact_solref(stiffness, zeta, mass)
    xml = f"""<mujoco><option timestep="1e-4" integrator="implicitfast" cone="elliptic"/>
      <worldbody><geom type="plane" size="0 0 1" solref="{tc} {zeta}"/>
      <body pos="0 0 0.1"><freejoint/><geom type="box" size="0.15 0.07 0.01" mass="{mass}"
        solref="{tc} {zeta}"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[2] = 0.01 + 1e-6  # just above the floor, falling at v0
    d.qvel[2] = -v0
    t_in = t_out = None
    while d.time < 0.2:
        mujoco.mj_step(m, d)
        if t_in is None and d.ncon:
            t_in = d.time
        if t_in is not None and not d.ncon:
            t_out = d.time
            break
    return t_out - t_in, d.qvel[2] / v0, zeta


@pytest.mark.parametrize("zeta", [0.16, 0.4])
def test_contact_softness_bounces_as_the_ground_spring_damper(zeta):
    mass, k = 157.0, 1e6  # one sole's 4 corners carry the device (single support)
    duration, restitution, zeta = _drop_box(mass, k, zeta)
    omega = math.sqrt(4 * k / mass)
    # half a damped period in contact, and the restitution of a damped oscillator
    assert duration == pytest.approx(math.pi / (omega * math.sqrt(1 - zeta**2)), rel=0.1)
    assert restitution == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)),
                                        rel=0.1)


def test_contact_options_reach_the_floor_and_the_soles_only(model):
    plant = Plant(model, PlantOptions(contact=ContactOptions.realistic()))
    m = plant.mj_model
    tc, zeta = contact_solref(1e6, 1.0, model.total_mass)
    assert (tc, zeta) == pytest.approx((1 / math.sqrt(4e6 / 157.0), 1.0))
    for g in ("floor", "l_sole_geom", "r_sole_geom"):
        assert m.geom_friction[m.geom(g).id, 0] == GROUND_FRICTION
        np.testing.assert_allclose(m.geom_solref[m.geom(g).id], (tc, zeta))
    assert model.mj_model.geom_friction[model.mj_model.geom("floor").id, 0] == 1.0  # untouched
    assert Plant(model).mj_model is model.mj_model  # the ideal plant shares the model


def test_hip_flexibility_deflects_as_a_series_spring(model):
    flex = HipFlexibility(stiffness=2e4, damping=50.0)
    plant = Plant(model, PlantOptions(actuation=ActuationOptions(hip_flexibility=flex)))
    assert plant.mj_model.nq == 21 and plant.mj_model.nv == 20
    names = [plant.mj_model.joint(i).name for i in range(plant.mj_model.njnt)]
    assert [names.index(n) for n in model.joint_names] == [1, 3, 4, 5, 6, 7, 8, 10, 11, 12,
                                                            13, 14]  # flex hinges at 2 and 9
    np.testing.assert_array_equal(plant.joint_qpos_index, [7, 9, 10, 11, 12, 13, 14, 16, 17,
                                                           18, 19, 20])
    np.testing.assert_array_equal(Plant(model).joint_qpos_index, np.arange(7, 19))
    np.testing.assert_array_equal(plant.measure().q, model.q_stand)  # encoders: rigid layout
    ctrl = StandPD(model, kp=3000.0, kd=80.0)
    # a steady sideways push loads the hip roll joints
    plant.pushes = None
    torso = plant.mj_model.body("torso").id
    for _ in range(3000):
        plant.data.xfrc_applied[torso, 1] = 60.0
        plant.step(ctrl(plant.measure()))
    roll = plant.measure().joint_tau[[1, 7]]
    assert np.all(np.abs(roll) > 2.0)
    # statics of a spring in series with the actuated joint: k theta = -tau
    np.testing.assert_allclose(plant.hip_flex_angles, -roll / flex.stiffness, rtol=0.02)
    assert np.all(np.abs(Plant(model).hip_flex_angles) == 0.0)


def test_realistic_preset_values_and_bad_options():
    real = ActuationOptions.realistic()
    assert 0.005 <= real.torque_time_constant == TORQUE_TIME_CONSTANT <= 0.010
    assert real.any and ContactOptions.realistic().any
    assert not ActuationOptions().any and not ContactOptions().any
    assert 0.6 <= ContactOptions.realistic().friction <= 0.8
    assert set(realistic_mechanics()) == {"actuation", "contact"}
    PlantOptions(**realistic_mechanics())
    for kwargs, field in (({"torque_time_constant": -1e-3}, "torque_time_constant"),
                          ({"peak_torque": (1.0, 2.0)}, "peak_torque"),
                          ({"coulomb_friction": -1.0}, "coulomb_friction"),
                          ({"rated_speed": 7.0}, "no_load_speed")):
        with pytest.raises(ConfigError) as err:
            ActuationOptions(**kwargs)
        assert err.value.diagnostics["field"] == field
    with pytest.raises(ConfigError, match="friction"):
        ContactOptions(friction=5.0)
    with pytest.raises(ConfigError, match="damping_ratio"):
        ContactOptions(stiffness=1e6, damping_ratio=0.0)
    with pytest.raises(ConfigError, match="stiffness"):
        HipFlexibility(stiffness=0.0)
