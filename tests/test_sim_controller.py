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
from sim.plant import PlantOptions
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


def _walking(model, config=None):
    exo = SimulatedExoskeleton(model, config=ExoConfig(step_length=0.12),
                               controller_config=config)
    exo.command("start")
    s = exo.tick()
    for _ in range(199):
        prev, s = s, exo.tick()  # s's tick controlled on prev's measurement
    return exo, prev, s


def _constant_plan(s, dx=0.01):
    row = s.eta.copy()
    row[0] += dx
    eta = np.tile(row, (50, 1))
    return eta, PlanSegment(t0=s.t - 0.05, dt=0.02, eta=eta, mu=np.zeros((50, 4)),
                            source="ddpc")


def test_planner_segment_is_the_com_target_and_late_plans_still_serve(model):
    """The paper's coupling (plan_filter 0): the plan's interpolated CoM is the IK target at
    once (in model coordinates: shifted by the measured-minus-model offset), bounded per axis."""
    exo, prev, s = _walking(model, ControllerConfig(plan_filter=0.0))
    ctl, cfg = exo.ctl, exo.controller_config
    eta, plan = _constant_plan(s)  # stamped in the past, still covers now
    exo.submit_plan(plan)
    offset = ctl.com_offset.copy()
    j = 3 * ctl.stance
    np.testing.assert_allclose(offset, ctl.anchor.rotation.T[:2, :2] @ prev.eta[j:j + 2]
                               - ctl.y_act[0:2], atol=1e-12)
    nominal = ctl.targets.y[0:2].copy()
    exo.tick()
    Rt = ctl.anchor.rotation.T[:2, :2]
    goal = Rt @ eta[0, j:j + 2] - offset
    first = ctl.targets.y[0:2].copy()  # blended in from the target in force (plan_blend)
    assert np.abs(first - goal).max() < np.abs(nominal - goal).max()
    for _ in range(300):  # 10 blend time constants
        exo.tick()
    goal = ctl.anchor.rotation.T[:2, :2] @ eta[0, j:j + 2] - ctl.com_offset
    assert ctl.targets.y[0:2] == pytest.approx(goal, abs=2e-4)  # the plan is the target
    assert 1e-3 < np.abs(ctl.deviation.d).max() <= cfg.plan_deviation_limit + 1e-12
    _, plan_far = _constant_plan(exo.tick(), dx=0.30)  # 30 cm away: held at the bound
    exo.submit_plan(plan_far)
    for _ in range(100):  # blended towards it (plan_blend), then held at the bound
        exo.tick()
        if ctl.deviation.clipped:
            break
    assert ctl.deviation.clipped
    assert np.abs(ctl.deviation.d).max() == pytest.approx(cfg.plan_deviation_limit)
    # Once it has run out, the target returns smoothly to the nominal reference.
    exo.submit_plan(PlanSegment(t0=0.0, dt=0.01, eta=eta[:2], mu=np.zeros((2, 4))))
    d0 = np.abs(ctl.deviation.d).max()
    exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    assert ctl.targets.y[0:2] == pytest.approx(seg_com[:2] + ctl.deviation.d, abs=1e-12)
    assert 0.9 * d0 < np.abs(ctl.deviation.d).max() < d0  # no jump back
    for _ in range(1000):  # 12.5 time constants: (1 + 12.5) e^-12.5 of the 5 cm left
        exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    assert ctl.targets.y[0:2] == pytest.approx(seg_com[:2], abs=5e-6)


def test_low_passed_coupling_when_plan_filter_is_set(model):
    """plan_filter > 0 keeps the former low-passed deviation (first tick: (w dt)^2 of it)."""
    exo, _, s = _walking(model, ControllerConfig(plan_filter=0.08))
    ctl, cfg = exo.ctl, exo.controller_config
    eta, plan = _constant_plan(s)
    exo.submit_plan(plan)
    offset = ctl.com_offset.copy()
    exo.tick()
    seg_com, _ = ctl.segment.com_at(ctl.phase)
    gain = (cfg.dt / cfg.plan_filter) ** 2
    expected = seg_com[:2] + gain * (eta[0, :2] - offset - seg_com[:2])
    assert ctl.targets.y[0:2] == pytest.approx(expected, abs=1e-12)


def test_plan_interpolation_positions_velocities_accelerations_exact_for_a_parabola():
    from sim.plan_coupling import interpolate

    dt, c = 0.02, np.array([0.5, -0.25])  # x = c t^2 (t from t0): v = 2 c t, a = 2 c
    t = np.arange(10) * dt
    eta = np.zeros((10, 6))
    eta[:, 3:5] = c * t[:, None] ** 2
    plan = PlanSegment(t0=1.0, dt=dt, eta=eta, mu=np.zeros((10, 4)))
    tq = 1.0 + 4.3 * dt  # inside the interval of points 4 and 5
    p, v, a = interpolate(plan, tq, 3)
    lin = 0.7 * eta[4, 3:5] + 0.3 * eta[5, 3:5]
    assert p == pytest.approx(lin, abs=1e-15)
    assert v == pytest.approx(2 * c * 4.3 * dt, abs=1e-12)  # central differences: exact
    assert a == pytest.approx(2 * c, abs=1e-9)
    _, v0, _ = interpolate(plan, 1.0, 3)  # second-order one-sided at the first point: exact
    assert v0 == pytest.approx([0.0, 0.0], abs=1e-12)
    p_end, _, _ = interpolate(plan, 5.0, 3)  # clamped past the end
    assert p_end == pytest.approx(eta[-1, 3:5], abs=1e-15)


def test_estop_latches_and_start_is_refused_until_reset(model):
    from core.errors import FaultError

    exo = SimulatedExoskeleton(model)
    exo.command("estop")
    s = exo.tick()
    assert s.mode == "idle" and s.faults & Fault.ESTOP  # it stood: nothing to stop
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


def test_the_drives_own_saturation_latches_the_limit_fault(model):
    """The controller's clip (400 N m) is far away; the plant's drives deliver at most 56 N m,
    a little less than standing needs (57 N m at one joint): their own report latches LIMIT
    after 0.2 s (``drive_limit_persistence``; before, a realistic plant's drives saturated
    unreported)."""
    exo = SimulatedExoskeleton(model, plant_options=PlantOptions(torque_limit=56.0))
    states, clipped = [], []
    for _ in range(260):
        states.append(exo.tick())
        clipped.append(exo.ctl.limited)
        if len(states) == 30:
            need = np.abs(exo.ctl.tau_last_good) > 56.0 + 1e-9  # commanded beyond the drives
            np.testing.assert_array_equal(exo.plant.drive_cut, need)
            assert need.any() and exo.plant.drive_saturated
    first = next(k for k, st in enumerate(states) if st.faults & Fault.LIMIT)
    assert not any(clipped[: first + 1])  # the controller's own clip had not cut
    assert 198 <= first <= 202, first
    ideal = SimulatedExoskeleton(model)
    assert not any(ideal.tick().faults & Fault.LIMIT for _ in range(260))
    assert not ideal.plant.drive_saturated  # the ideal plant's drives never saturate


def test_a_drive_cut_broken_by_one_tick_starts_over(model):
    """LIMIT counts one joint's *unbroken* run: 150 ticks cut, one delivered, 150 cut again
    (300 cut ticks in 301) latch nothing; the second run's 200th tick latches it."""
    exo = SimulatedExoskeleton(model)
    cut = np.zeros(12, dtype=bool)
    exo.plant = _ForgedDrives(exo.plant, cut)  # only the drives' report is forged
    for k in range(301):
        cut[3] = k != 150
        assert not exo.tick().faults & Fault.LIMIT, k
    for k in range(50):  # the second run's ticks 151-200
        assert bool(exo.tick().faults & Fault.LIMIT) == (k == 49), k


class _ForgedDrives:
    """A plant whose drives report the cut the test sets (everything else delegated)."""

    def __init__(self, plant, cut):
        self._plant, self._cut = plant, cut

    @property
    def drive_saturated(self):
        return bool(self._cut.any())

    @property
    def drive_cut_view(self):
        return self._cut

    def __getattr__(self, name):
        return getattr(self._plant, name)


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


def _nominal_plan(exo, t0, n=12, dt=0.02):
    """A plan whose CoM is the controller's own nominal CoM (stance frame, current segment),
    in measured coordinates (the controller subtracts its measured-minus-model offset)."""
    from sim.tasks import segment_com

    ctl = exo.ctl
    seg, j = ctl.segment, 3 * ctl.stance
    R2 = ctl.anchor.rotation[:2, :2]
    eta = np.zeros((n, 6))
    for k in range(n):
        tau = (t0 + k * dt - ctl.t_seg) / seg.duration
        (cx, cy, cz), _ = segment_com(seg, tau)
        eta[k, j:j + 2] = R2 @ (np.array([cx, cy]) + ctl.com_offset)
        eta[k, j + 2] = cz
    return PlanSegment(t0=t0, dt=dt, eta=eta, mu=np.zeros((n, 4)), source="ddpc")


@pytest.mark.parametrize("plan_filter", [0.0, 0.08])
def test_a_plan_of_the_nominal_com_gives_the_nominal_torques(model, plan_filter):
    """Replanned at 100 Hz with the nominal CoM itself, the coupling must change nothing the
    joints see: the targets, and qdd_d with the plan's interpolated acceleration in place of
    the differenced CoM velocity (a wrong frame or sign there moves qdd_d by ~J^-1 a_com)."""
    cfg = ControllerConfig(plan_filter=plan_filter, qdd_filter=0.0)
    planned, _, _ = _walking(model, cfg)
    free, _, _ = _walking(model, cfg)
    for _ in range(4000):  # into the first single-support step (CoM swinging sideways)
        planned.tick()
        free.tick()
        if planned.ctl.segment.kind == "single" and planned.ctl.phase > 0.1:
            break
    assert planned.ctl.segment.kind == free.ctl.segment.kind == "single"
    d_tau, d_qdd, d_y = [], [], []
    for k in range(150):
        if k % 10 == 0:
            planned.submit_plan(_nominal_plan(planned, planned.ctl.t_seg
                                              + planned.ctl.phase * planned.ctl.segment.duration))
        a, b = planned.tick(), free.tick()
        d_tau.append(np.abs(a.tau - b.tau).max())
        d_qdd.append(np.abs(planned.ctl.qdd_d - free.ctl.qdd_d).max())
        d_y.append(np.abs(planned.ctl.targets.y[0:2] - free.ctl.targets.y[0:2]).max())
    assert planned.ctl.deviation.planned_ticks >= 140
    assert max(d_y) < 2e-4  # 0.2 mm: the 20 ms interpolation of a smooth CoM
    assert max(d_qdd) < 0.5  # rad/s^2 (J^-1 a_com alone is several rad/s^2)
    assert max(d_tau) < 5.0  # N m
