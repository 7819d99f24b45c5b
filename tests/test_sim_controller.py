"""Whole-body IK (Jacobians vs finite differences, convergence) and the low-level controller."""

import numpy as np
import pinocchio as pin
import pytest

from core.errors import ConfigError, SolverError
from core.types import LEFT, RIGHT, Fault, PlanSegment
from sim.controller import ControllerConfig
from sim.exoskeleton import ExoConfig, FallConfig, SimulatedExoskeleton
from sim.ik import IKConfig, WholeBodyIK
from sim.model import build_model
from sim.profile import load_profile
from sim.tasks import flatten


@pytest.fixture(scope="module")
def model():
    return build_model(load_profile("default"))


def _perturbed(model, seed=0, scale=0.05):
    rng = np.random.default_rng(seed)
    return pin.integrate(model.pin_model, model.q_stand, scale * rng.standard_normal(18))


def _task_values(ik, q, stance, targets):
    ik.q[:] = q
    ik._linearize(stance, *targets)
    return ik.err.copy(), ik.J.copy()


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_ik_jacobian_matches_finite_differences(model, stance):
    """d err / d q = -J near the targets (Jlog ~ I): checked on every one of the 18 rows."""
    pm = model.pin_model
    ik = WholeBodyIK(pm, model.sole_sites, IKConfig())
    q0 = _perturbed(model, seed=stance)
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q0)
    # Targets at the current pose: err(q0) = 0 and d err = -J dq exactly to first order.
    targets = (
        pin.SE3(data.oMf[ik.sole_ids[stance]]),
        pin.SE3(data.oMf[ik.sole_ids[1 - stance]]),
        pin.centerOfMass(pm, data, q0).copy(),
        data.oMi[1].rotation.copy(),
    )
    e0, J = _task_values(ik, q0, stance, targets)
    assert np.abs(e0).max() < 1e-12
    h = 1e-6
    J_fd = np.empty((18, 18))
    for i in range(18):
        dq = np.zeros(18)
        dq[i] = h
        ep, _ = _task_values(ik, pin.integrate(pm, q0, dq), stance, targets)
        em, _ = _task_values(ik, pin.integrate(pm, q0, -dq), stance, targets)
        J_fd[:, i] = -(ep - em) / (2 * h)
    assert np.abs(J_fd - J).max() < 1e-6


def test_ik_converges_quadratically_to_reachable_targets(model):
    pm = model.pin_model
    ik = WholeBodyIK(pm, model.sole_sites, IKConfig(iterations=6, tolerance=1e-20, verify=True))
    q_goal = _perturbed(model, seed=7, scale=0.03)
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q_goal)
    targets = (
        pin.SE3(data.oMf[ik.sole_ids[LEFT]]),
        pin.SE3(data.oMf[ik.sole_ids[RIGHT]]),
        pin.centerOfMass(pm, data, q_goal).copy(),
        data.oMi[1].rotation.copy(),
    )
    ik.reset(model.q_stand)
    res = ik.solve(LEFT, *targets)
    assert res.residual < 1e-10
    # The solution meets the targets (not necessarily q_goal: 18 tasks, 18 dofs, same here).
    assert np.abs(pin.difference(pm, res.q, q_goal)).max() < 1e-8


def test_ik_refuses_unreachable_targets(model):
    pm = model.pin_model
    ik = WholeBodyIK(pm, model.sole_sites, IKConfig(iterations=2, verify=True))
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, model.q_stand)
    com_far = pin.centerOfMass(pm, data, model.q_stand) + np.array([0.0, 0.0, 0.5])
    ik.reset(model.q_stand)
    with pytest.raises(SolverError):
        ik.solve(
            LEFT, pin.SE3(data.oMf[ik.sole_ids[0]]), pin.SE3(data.oMf[ik.sole_ids[1]]),
            com_far, np.eye(3),
        )


def test_flatten_keeps_yaw_and_position():
    M = pin.SE3(pin.utils.rpyToMatrix(0.1, -0.2, 0.3), np.array([1.0, 2.0, 3.0]))
    F = flatten(M)
    assert pin.rpy.matrixToRpy(F.rotation) == pytest.approx([0.0, 0.0, 0.3])
    assert F.translation == pytest.approx([1.0, 2.0, 3.0])


def test_config_validation():
    with pytest.raises(ConfigError, match="K_D"):
        ControllerConfig(K_D=-1.0)
    with pytest.raises(ConfigError, match="switch_min_phase"):
        ControllerConfig(switch_min_phase=1.5)
    with pytest.raises(ConfigError, match="iterations"):
        IKConfig(iterations=0)
    with pytest.raises(ConfigError, match="max_tilt"):
        FallConfig(max_tilt=2.0)


def test_stands_5_s(model):
    exo = SimulatedExoskeleton(model)
    com0 = exo.plant.ground_truth().com.copy()
    states = [exo.tick() for _ in range(5000)]
    last = states[-1]
    assert last.mode == "idle" and last.faults == 0
    assert last.t == pytest.approx(5.0, abs=1e-9)
    # CoM held within 5 mm, weight shared by the feet, within the torque limits.
    assert np.abs(last.com - com0).max() < 5e-3
    assert last.force_l + last.force_r == pytest.approx(model.weight, rel=0.02)
    assert min(last.force_l, last.force_r) > 0.3 * model.weight
    assert max(np.abs(s.tau).max() for s in states) <= model.torque_limits.max()


def test_planner_segment_moves_the_com_and_late_plans_still_serve(model):
    exo = SimulatedExoskeleton(model, config=ExoConfig(step_length=0.12))
    exo.command("start")
    s = exo.tick()
    for _ in range(199):
        prev, s = s, exo.tick()  # s's tick controlled on prev's measurement
    ctl, cfg = exo.ctl, exo.controller_config
    # A plan stamped in the past still covers now: the CoM target moves towards it, through
    # the critically damped deviation filter (first step: d = (w dt)^2 (plan - nominal)).
    row = s.eta.copy()
    row[0] += 0.01
    eta = np.tile(row, (50, 1))
    plan = PlanSegment(t0=s.t - 0.05, dt=0.02, eta=eta, mu=np.zeros((50, 4)), source="ddpc")
    exo.submit_plan(plan)
    # Plans are in measured coordinates: the last measured-minus-model CoM offset shifts them.
    offset = ctl.com_offset.copy()
    j = 3 * ctl.stance
    np.testing.assert_allclose(offset, ctl.anchor.rotation.T[:2, :2] @ prev.eta[j:j + 2]
                               - ctl.y_act[0:2], atol=1e-12)
    exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    gain = (cfg.dt / cfg.plan_filter) ** 2
    expected = seg_com[:2] + gain * (eta[0, :2] - offset - seg_com[:2])
    assert ctl.targets.y[0:2] == pytest.approx(expected, abs=1e-12)
    for _ in range(100):
        exo.tick()
    d_planned = ctl.deviation.d.copy()
    assert np.abs(d_planned).max() > 1e-3  # the plan moved the CoM target by millimetres
    assert np.abs(d_planned).max() <= cfg.plan_deviation_limit + 1e-12
    # Once it has run out, the target returns smoothly to the nominal reference.
    exo.submit_plan(PlanSegment(t0=0.0, dt=0.01, eta=eta[:2], mu=np.zeros((2, 4))))
    exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    assert ctl.targets.y[0:2] == pytest.approx(seg_com[:2] + ctl.deviation.d, abs=1e-12)
    assert np.abs(ctl.deviation.d).max() > 0
    for _ in range(1000):
        exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    assert ctl.targets.y[0:2] == pytest.approx(seg_com[:2], abs=1e-6)


def test_estop_latches_and_start_is_refused_until_reset(model):
    from core.errors import FaultError

    exo = SimulatedExoskeleton(model)
    exo.command("estop")
    s = exo.tick()
    assert s.mode == "estop" and s.faults & Fault.ESTOP
    with pytest.raises(FaultError):
        exo.command("start")
    exo.command("reset")
    assert exo.tick().faults == 0
    exo.command("start")
    assert exo.tick().mode == "walking"


def test_unknown_command_and_bad_step_length(model):
    exo = SimulatedExoskeleton(model)
    with pytest.raises(ConfigError, match="unknown command"):
        exo.command("dance")
    with pytest.raises(ConfigError, match="step length"):
        exo.command("set_step_length", value=0.5)


def test_nonfinite_torque_is_rejected(model):
    exo = SimulatedExoskeleton(model)
    for _ in range(10):
        exo.tick()
    good = exo.ctl.tau_last_good.copy()
    m = exo.plant.measure()
    v = m.v.copy()
    v[8] = np.nan
    tau = exo.ctl.update(m.t, m.q, v, m.sole_normal)
    assert exo.ctl.nonfinite and np.all(np.isfinite(tau))
    assert tau == pytest.approx(good)


def test_persistent_torque_saturation_latches_the_limit_fault(model):
    exo = SimulatedExoskeleton(model, controller_config=ControllerConfig(torque_limit=5.0))
    states = [exo.tick() for _ in range(60)]
    assert not states[10].faults & Fault.LIMIT  # saturated, but not for 50 ms yet
    assert states[-1].faults & Fault.LIMIT


def test_push_and_profile_commands(model):
    from core.errors import FaultError

    exo = SimulatedExoskeleton(model)
    exo.command("push", force=30.0, duration=0.05, direction=(0.0, 2.0, 0.0))
    exo.tick()
    assert exo._meas.push == pytest.approx([0.0, 30.0, 0.0])
    for _ in range(60):
        exo.tick()
    assert exo._meas.push == pytest.approx([0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="direction"):
        exo.command("push", force=10.0, direction=(0.0, 0.0, 0.0))
    exo.command("profile", name="user163_52kg")
    assert exo.model.profile.name == "user163_52kg" and exo.tick().mode == "idle"
    exo.command("start")
    with pytest.raises(FaultError, match="profile"):
        exo.command("profile", name="default")
