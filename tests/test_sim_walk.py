"""Closed-loop walking: the nominal gait walks, a hard push makes it fall, the CLI reports."""

import json

import numpy as np
import pytest

from ddpc.cli import main
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.model import build_model
from sim.profile import list_profiles, load_profile
from sim.push import PushSchedule
from sim.walk_session import SessionConfig, walk_session


def _walk(profile, step_length, duration, pushes=None):
    exo = SimulatedExoskeleton(
        build_model(load_profile(profile)), config=ExoConfig(step_length=step_length),
        pushes=pushes,
    )
    return exo, walk_session(exo, SessionConfig(duration=duration))


def test_walks_two_steps_and_reports_them():
    exo, m = _walk("default", 0.12, 4.0)
    assert not m.fell and m.time_walked == pytest.approx(4.0)
    # Touchdowns: 1.5 s double support, then the half step and one full step (force switch).
    assert m.steps == 2
    assert m.step_length_mean == pytest.approx(0.12, abs=0.005)
    assert 0.0 < m.cop_offset_mean < 0.07  # inside the 0.30 x 0.14 sole
    assert 0.0 < m.tracking_error < 1e-3
    assert exo.tick().mode == "walking"


def test_hard_push_falls_and_the_metrics_say_so():
    # 400 N along -x for 0.2 s in the second step: the nominal gait falls backwards.
    push = PushSchedule.impulse(3.2, (-400.0, 0.0, 0.0), 0.2)
    exo, m = _walk("default", 0.12, 6.0, pushes=push)
    assert m.fell
    assert 3.2 < m.time_walked < 6.0
    s = exo.tick()
    assert s.mode == "fallen" and s.faults & 1
    assert np.all(s.tau == 0.0)
    # The same gait without the push walks the whole time (see the test above and the slow
    # matrix); a reset stands it up again.
    exo.command("reset")
    assert exo.tick().mode == "idle"


def test_ddpc_walk_prints_json_metrics(capsys):
    assert main(["walk", "--duration", "2", "--json"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    out = json.loads(line)
    for key in ("fell", "time_walked", "steps", "step_length_mean", "cop_offset_mean",
                "cop_x_mean", "cop_y_mean", "tracking_error", "real_time_factor"):
        assert key in out
    assert out["fell"] is False and out["time_walked"] == pytest.approx(2.0)


def test_ddpc_walk_records_every_tick(tmp_path):
    from sim.dataset import read_dataset

    path = tmp_path / "run.npz"
    assert main(["walk", "--duration", "0.5", "--json", "--record", str(path)]) == 0
    ds = read_dataset(path)
    assert ds.n_ticks == 500
    assert ds.meta.profile == "default" and ds.meta.gait["step_length"] == 0.12
    assert ds.arrays["t"][-1] == pytest.approx(0.5)


@pytest.mark.slow
@pytest.mark.parametrize("step_length", [0.10, 0.12, 0.15])
@pytest.mark.parametrize("profile", list_profiles())
def test_walks_11_s_for_every_profile(profile, step_length):
    _, m = _walk(profile, step_length, 11.0)
    assert not m.fell and m.time_walked == pytest.approx(11.0)
    assert m.steps == 9
    assert m.step_length_mean == pytest.approx(step_length, abs=0.005)


def _run_until(exo, t_end, predicate=lambda s: False):
    s = exo.tick()
    while s.t < t_end and not predicate(s):
        s = exo.tick()
    return s


def test_stop_finishes_the_step_and_stands_with_feet_together():
    exo = SimulatedExoskeleton(build_model(load_profile("default")))
    exo.command("start")
    _run_until(exo, 3.0)
    exo.command("stop")
    assert exo.mode == "stopping"
    s = _run_until(exo, 9.0, lambda s: s.mode == "standing")
    assert s.mode == "standing" and s.faults == 0
    # Current step, the closing step, then double support: done within ~3.5 s of the stop.
    assert s.t < 6.6
    assert s.foot_l[0] == pytest.approx(s.foot_r[0], abs=0.01)
    s = _run_until(exo, s.t + 1.0)
    assert s.mode == "standing" and min(s.force_l, s.force_r) > 0.2 * exo.model.weight


@pytest.mark.slow
def test_step_length_change_while_walking():
    exo = SimulatedExoskeleton(build_model(load_profile("default")),
                               config=ExoConfig(step_length=0.10))
    exo.command("start")
    _run_until(exo, 4.0)
    exo.command("set_step_length", value=0.15)
    s = _run_until(exo, 11.0)
    assert s.mode == "walking"
    lengths = [length for length, full in exo.touchdowns if full]
    assert lengths[0] == pytest.approx(0.10, abs=0.005)
    assert lengths[-1] == pytest.approx(0.15, abs=0.005)


def test_stop_in_the_initial_double_support_stands_at_once():
    exo = SimulatedExoskeleton(build_model(load_profile("default")))
    exo.command("start")
    _run_until(exo, 0.8)
    exo.command("stop")
    s = _run_until(exo, 3.2)  # the return: 0.15 + 0.4 + 1.5 + 0.3 s (sim.gait_return)
    assert s.mode == "standing" and s.step_index == 0
    assert min(s.force_l, s.force_r) > 0.05 * exo.model.weight


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_randomized_plant_walks_with_the_nominal_controller(seed):
    from sim.randomize import ModelRandomization

    profile = load_profile("default")
    nominal = build_model(profile)
    plant_model = build_model(profile, ModelRandomization(seed=seed))
    exo = SimulatedExoskeleton(plant_model, controller_model=nominal,
                               config=ExoConfig(step_length=0.15))
    assert exo.ctl.model is nominal.pin_model  # the controller keeps the nominal model
    m = walk_session(exo, SessionConfig(duration=11.0))
    assert not m.fell and m.steps == 9
    assert m.step_length_mean == pytest.approx(0.15, abs=0.005)


@pytest.mark.slow
def test_walks_with_a_2_ms_measurement_delay_and_sensor_noise():
    from sim.plant import PlantOptions
    from sim.plant_options import SensorNoise

    noise = SensorNoise(joint_pos=1e-4, joint_vel=1e-2, base_orientation=1e-3, force=5.0)
    exo = SimulatedExoskeleton(build_model(load_profile("default")),
                               plant_options=PlantOptions(delay=0.002, noise=noise, seed=3))
    m = walk_session(exo, SessionConfig(duration=11.0))
    assert not m.fell and m.steps == 9


def test_metrics_recorder_exact_values():
    from sim.metrics import MetricsRecorder

    rec = MetricsRecorder(0.001)
    y_des = np.zeros(12)
    y_act = np.zeros(12)
    y_act[0] = 1.0  # CoM error: not in the tracking error
    y_act[5] = 1.0  # pelvis yaw: not either
    y_act[6] = 0.02  # swing x: counted
    tau = np.array([-450.0] + [0.0] * 11)
    for k in range(1000):  # left stance: outward is +y; right stance: -y
        cop = np.array([0.03, 0.04]) if k < 500 else np.array([0.03, -0.04])
        rec.tick(True, True, cop, y_act, y_des, tau, stance=0 if k < 500 else 1)
    rec.tick(True, False, np.array([0.5, 0.5]), y_act, y_des, tau, 0)  # double support
    rec.tick(False, False, np.zeros(2), y_act, y_des, tau)
    rec.touchdown(0.06, False)
    rec.touchdown(0.118, True)
    rec.touchdown(0.122, True)
    m = rec.result(wall_time=0.5)
    assert m.time_walked == pytest.approx(1.001) and m.duration == pytest.approx(1.002)
    assert m.cop_offset_mean == pytest.approx(0.05)
    assert m.cop_x_mean == pytest.approx(0.03) and m.cop_y_mean == pytest.approx(0.04)
    assert m.tracking_error == pytest.approx(0.02**2 * 1.0)
    assert m.steps == 3 and m.step_length_mean == pytest.approx(0.12)
    assert m.max_torque == 450.0 and m.real_time_factor == pytest.approx(2.004)
    rec.fall()
    assert rec.result(1.0).fell


def test_metrics_count_each_drives_longest_unbroken_cut():
    """Knee (joint 3) cut 40 ticks, a break, 25; right ankle roll (11) 60 ticks in one run,
    overlapping the knee's; ticks while standing do not count."""
    from sim.metrics import MetricsRecorder

    rec = MetricsRecorder(0.001)
    z, tau = np.zeros(12), np.zeros(12)
    assert rec.result(1.0).drive_cut_joint == "" and rec.result(1.0).drive_cut_longest == 0.0
    cut = np.zeros(12, dtype=bool)
    for k in range(200):
        cut[:] = False
        cut[3] = k < 40 or 41 <= k < 66
        cut[11] = 100 <= k < 160
        rec.tick(True, True, np.zeros(2), z, z, tau, 0, cut)
    cut[:] = True
    for _ in range(500):  # standing: the drives' cuts are not the walk's
        rec.tick(False, False, np.zeros(2), z, z, tau, 0, cut)
    m = rec.result(1.0)
    assert m.drive_cut_longest == pytest.approx(0.060) and m.drive_cut_joint == "r_ankle_roll"
    assert m.drive_cut_fraction == pytest.approx((65 + 60) / 200)
    rec = MetricsRecorder(0.001)
    for k in range(50):
        cut[:] = False
        cut[3] = k < 45
        rec.tick(True, True, np.zeros(2), z, z, tau, 0, cut)
    assert rec.result(1.0).drive_cut_longest == pytest.approx(0.045)
    assert rec.result(1.0).drive_cut_joint == "l_knee"


def test_realistic_drives_cut_the_ankle_roll_at_touchdown_and_the_walk_reports_it():
    """The default user's 0.12 m walk on the realistic plant: at the touchdowns the ankle-roll
    drives deliver their peak and no more (read from the delivered torque, not the drives'
    report); the walk's metrics count the same runs, shorter than LIMIT's 0.2 s."""
    from bridge.sim_adapter import make_sim_backend
    from core.types import Fault
    from sim.actuation_options import PEAK_TORQUE

    b = make_sim_backend(step_length=0.12, plant="realistic")
    exo, peak = b.exo, float(PEAK_TORQUE[5])  # ankle roll
    run, longest = 0, 0

    def on_tick(state):
        nonlocal run, longest
        at_peak = abs(abs(exo.plant.delivered_torque[11]) - peak) < 1e-9
        run = run + 1 if at_peak and state.mode == "walking" else 0
        longest = max(longest, run)

    m = walk_session(exo, SessionConfig(duration=4.0), on_tick=on_tick)
    assert not m.fell and not exo.faults & Fault.LIMIT
    assert longest >= 20  # the right ankle roll sat at its peak for 20 ms or more
    assert m.drive_cut_longest >= longest * exo.dt - 1e-9
    assert m.drive_cut_longest < ExoConfig().drive_limit_persistence
    assert m.drive_cut_joint.endswith("ankle_roll") and 0.0 < m.drive_cut_fraction < 0.1
