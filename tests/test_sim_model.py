"""Model consistency: one MJCF, MuJoCo and Pinocchio agree; standing pose; Jacobians."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from sim import convert, device
from sim.model import build_model, standing_com, standing_com_offset
from sim.profile import list_profiles, load_profile, profile_from_dict


@pytest.fixture(scope="module")
def default_model(tmp_path_factory):
    return build_model(load_profile("default"), cache_dir=tmp_path_factory.mktemp("models"))


def _random_state(model, rng):
    q = model.q_stand.copy()
    q[:3] += rng.normal(0, 0.05, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(model.lower_limits, model.upper_limits)
    v = rng.normal(0, 1.0, 18)
    return q, v


def _mj_state(model, q, v):
    d = mujoco.MjData(model.mj_model)
    convert.pin_to_mj_q(q, d.qpos)
    convert.pin_to_mj_v(q, v, d.qvel)
    mujoco.mj_forward(model.mj_model, d)
    return d


def test_joint_layout_and_masses(default_model):
    m = default_model
    assert m.joint_names[:6] == (
        "l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll"
    )
    assert m.joint_names[6] == "r_hip_yaw" and len(m.joint_names) == 12
    assert m.pin_model.nq == 19 and m.pin_model.nv == 18
    assert m.total_mass == pytest.approx(82.0 + 75.0, abs=1e-12)
    assert sum(m.mj_model.body_mass) == pytest.approx(157.0, abs=1e-12)
    assert sum(i.mass for i in m.pin_model.inertias) == pytest.approx(157.0, abs=1e-12)


def test_empty_device_weighs_82kg(tmp_path):
    p = profile_from_dict({"name": "empty", "height": 1.75, "mass": 0.0})
    assert build_model(p, cache_dir=tmp_path).total_mass == pytest.approx(82.0, abs=1e-12)


def test_payload_adds_its_mass(tmp_path):
    p = load_profile("user163_52kg_vest14")
    m = build_model(p, cache_dir=tmp_path)
    assert m.total_mass == pytest.approx(82.0 + 52.0 + 14.0, abs=1e-12)
    torso = m.mj_model.body("torso").id
    plain = build_model(load_profile("user163_52kg"), cache_dir=tmp_path)
    assert m.mj_model.body_mass[torso] - plain.mj_model.body_mass[torso] == pytest.approx(14.0)


def _variants():
    yield from ((name, None) for name in list_profiles())
    yield ("default", 3)  # a randomized model


@pytest.mark.parametrize(("name", "seed"), list(_variants()))
def test_mujoco_and_pinocchio_agree(name, seed, tmp_path):
    from sim.randomize import ModelRandomization

    rand = None if seed is None else ModelRandomization(seed)
    m = build_model(load_profile(name), rand, cache_dir=tmp_path)
    data = m.pin_model.createData()
    rng = np.random.default_rng(3)
    full = np.zeros((18, 18))
    for _ in range(5):
        q, v = _random_state(m, rng)
        d = _mj_state(m, q, v)
        com_pin = pin.centerOfMass(m.pin_model, data, q)
        np.testing.assert_allclose(d.subtree_com[1], com_pin, atol=1e-13)
        M_pin = pin.crba(m.pin_model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        mujoco.mj_fullM(m.mj_model, d, full)
        # MuJoCo's free-joint linear velocity is in the world frame: v_pin = T qvel
        T = np.eye(18)
        T[:3, :3] = convert.base_rotation_mj(d.qpos).T
        np.testing.assert_allclose(full, T.T @ M_pin @ T, atol=1e-12)
        # kinetic energies agree, which checks the velocity conversion too
        assert 0.5 * v @ M_pin @ v == pytest.approx(0.5 * d.qvel @ full @ d.qvel, rel=1e-12)
        pin.framesForwardKinematics(m.pin_model, data, q)
        for site in m.sole_sites:
            fid = m.pin_model.getFrameId(site)
            np.testing.assert_allclose(d.site(site).xpos, data.oMf[fid].translation, atol=1e-13)
            np.testing.assert_allclose(
                d.site(site).xmat.reshape(3, 3), data.oMf[fid].rotation, atol=1e-13
            )


def test_conversion_round_trip():
    rng = np.random.default_rng(0)
    qpos = rng.normal(size=19)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = rng.normal(size=18)
    q = convert.mj_to_pin_q(qpos)
    assert q[6] == qpos[3] and np.array_equal(q[3:6], qpos[4:7])
    np.testing.assert_array_equal(convert.pin_to_mj_q(q), qpos)
    v = convert.mj_to_pin_v(qpos, qvel)
    np.testing.assert_allclose(convert.pin_to_mj_v(q, v), qvel, atol=1e-14)
    R = convert.base_rotation_mj(qpos)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R, pin.Quaternion(q[6], *q[3:6]).toRotationMatrix(), atol=1e-14)


def test_standing_pose(default_model):
    m = default_model
    data = m.pin_model.createData()
    pin.framesForwardKinematics(m.pin_model, data, m.q_stand)
    soles = [data.oMf[m.pin_model.getFrameId(s)] for s in m.sole_sites]
    for sole in soles:
        assert sole.translation[2] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(sole.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose((soles[0].translation + soles[1].translation)[:2], 0, atol=1e-12)
    assert soles[0].translation[1] == pytest.approx(device.HIP_SPACING / 2, abs=1e-12)
    com = standing_com(m)
    assert 0.83 < com[2] < 0.87
    assert -0.122 <= com[0] <= -0.106  # the paper's standing CoM x range
    assert np.all(m.q_stand[7:] >= m.lower_limits) and np.all(m.q_stand[7:] <= m.upper_limits)


@pytest.mark.parametrize("name", list_profiles())
def test_every_shipped_profile_stands_on_its_soles(name, tmp_path):
    com = standing_com_offset(load_profile(name), cache_dir=tmp_path)
    half = device.SOLE_SIZE[0] / 2
    assert -half + 0.02 < com[0] < half  # CoM over the support polygon, 2 cm margin
    assert com[1] == pytest.approx(0.0, abs=1e-12)


def _fd_jacobian(fn, model, q, eps=1e-6):
    J = np.zeros((3, 18))
    for k in range(18):
        dv = np.zeros(18)
        dv[k] = eps
        J[:, k] = (fn(pin.integrate(model, q, dv)) - fn(pin.integrate(model, q, -dv))) / (2 * eps)
    return J


def test_sole_and_com_jacobians_match_finite_differences(default_model):
    m = default_model
    pm = m.pin_model
    data = pm.createData()
    q, _ = _random_state(m, np.random.default_rng(7))
    for site in m.sole_sites:
        fid = pm.getFrameId(site)

        def pos(qq, fid=fid):
            pin.framesForwardKinematics(pm, data, qq)
            return data.oMf[fid].translation.copy()

        pin.computeJointJacobians(pm, data, q)
        pin.framesForwardKinematics(pm, data, q)
        J = pin.getFrameJacobian(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(J, _fd_jacobian(pos, pm, q), atol=1e-7)
    Jc = pin.jacobianCenterOfMass(pm, data, q)
    Jc_fd = _fd_jacobian(lambda qq: pin.centerOfMass(pm, data, qq).copy(), pm, q)
    np.testing.assert_allclose(Jc, Jc_fd, atol=1e-7)


def test_mujoco_site_jacobian_matches_pinocchio(default_model):
    m = default_model
    q, v = _random_state(m, np.random.default_rng(11))
    d = _mj_state(m, q, v)
    data = m.pin_model.createData()
    pin.forwardKinematics(m.pin_model, data, q, v)
    pin.updateFramePlacements(m.pin_model, data)
    jacp = np.zeros((3, 18))
    for site in m.sole_sites:
        mujoco.mj_jacSite(m.mj_model, d, jacp, None, d.site(site).id)
        fid = m.pin_model.getFrameId(site)
        vel_pin = pin.getFrameVelocity(m.pin_model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(jacp @ d.qvel, vel_pin, atol=1e-12)


def test_same_content_reuses_one_file(tmp_path):
    a = build_model(load_profile("default"), cache_dir=tmp_path)
    b = build_model(load_profile("default"), cache_dir=tmp_path)
    assert a.mjcf_path == b.mjcf_path and len(list(tmp_path.glob("*.xml"))) == 1
    a.mjcf_path.write_text("<mujoco>damaged")
    c = build_model(load_profile("default"), cache_dir=tmp_path)
    assert c.mjcf_path == a.mjcf_path and c.total_mass == a.total_mass
    assert "<freejoint" in c.mjcf_path.read_text()


def test_unusable_cache_dir_is_a_model_error(tmp_path):
    from core.errors import ModelError

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ModelError, match="cannot build the model for profile 'default'"):
        build_model(load_profile("default"), cache_dir=blocker / "models")
