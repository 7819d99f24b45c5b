"""A stop or E-STOP during a walk's start (the initial double support) brings the device
back to a stand instead of freezing it mid-shift.

Before :mod:`sim.gait_return` the device held the CoM where it was, cancelling its sideways
velocity (up to 0.19 m/s) in one tick, and re-started the IK from the measured posture: on
the realistic plant the stance sole is on its edge then (0.3 rad of roll at 0.4 s: the ankle
roll reaches its 82 N m peak) and the IK's first Newton step exceeded its bound, a fall at
the first tick after an E-STOP 0.5 s into the start (the console's E-STOP browser test fell
the same way).
"""

import numpy as np
import pytest

from core.types import Fault
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.gait import DOUBLE
from sim.gait_return import return_to_stand
from sim.model import build_model
from sim.plant_presets import plant_options
from sim.profile import load_profile


def _started(plant: str) -> SimulatedExoskeleton:
    nominal = build_model(load_profile("default"))
    exo = SimulatedExoskeleton(nominal, controller_model=nominal,
                               config=ExoConfig(step_length=0.12, duration=1.0),
                               plant_options=plant_options(plant))  # fmt: skip
    for _ in range(2000):
        exo.tick()
    exo.command("start")
    return exo


def _return_after(plant: str, ticks: int):
    """(exo, segment, plan time, return plan) ``ticks`` ms into a start on ``plant``."""
    exo = _started(plant)
    for _ in range(ticks):
        exo.tick()
    ctl, t = exo.ctl, exo._meas.t
    return exo, ctl.segment, t, return_to_stand(exo.gait, ctl.plan, ctl.segment, t)


@pytest.mark.parametrize("command", ["estop", "stop"])
def test_a_stop_half_way_through_the_start_stands_on_the_realistic_plant(command):
    exo = _started("realistic")
    for _ in range(500):  # 0.5 s: the weight half on the first stance sole
        exo.tick()
    assert exo.ctl.segment.kind == DOUBLE and exo.mode == "walking"
    exo.command(command)
    modes = []
    for _ in range(6000):
        s = exo.tick()
        if not modes or modes[-1] != s.mode:
            modes.append(s.mode)
    assert s.mode == "standing", modes
    assert "walking" not in modes
    assert bool(s.faults & Fault.ESTOP) == (command == "estop")
    assert not s.faults & Fault.FALL
    truth = exo.plant.ground_truth()
    assert truth.com[2] > 0.8  # upright [m]


def test_the_return_starts_where_the_shift_is_and_ends_at_rest_where_it_began():
    _, seg, t, ret = _return_after("ideal", 400)
    (r,) = ret.segments
    p0, v0 = seg.com_at((t - seg.t0) / seg.duration)
    p1, v1 = r.com_at(0.0)
    np.testing.assert_allclose(p1, p0, atol=2e-4)  # no step in the target [m]
    np.testing.assert_allclose(v1, v0, atol=2e-3)  # nor in its velocity [m/s]
    assert np.linalg.norm(v0[:2]) > 0.05  # the shift was under way
    p_end, v_end = r.com_at(1.0)
    start = seg.com[0]  # where the shift began (the standing CoM, rel. the stance sole)
    np.testing.assert_allclose(p_end, start, atol=3e-3)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-9)
    assert r.kind == DOUBLE and r.t0 == t
    np.testing.assert_array_equal(r.stance_foot, seg.stance_foot)  # the feet stay
    np.testing.assert_array_equal(r.swing_target, seg.swing_start)


def test_the_return_is_a_lip_motion_continuous_at_the_stop():
    """0.42 s into the shift (the CoM at 0.17 m/s sideways): the return's ZMP is the
    cart-table ZMP of its own CoM (``x - a / omega^2``, by finite differences of the planned
    positions), it starts at the ZMP the CoM had and never leaves the soles' span. The old
    preview plan reversed the CoM within 20 ms (39 m/s^2)."""
    from sim.zmp_preview import GRAVITY

    exo, seg, t, ret = _return_after("realistic", 420)
    dt, omega2 = 1e-3, GRAVITY / exo.gait.com_height
    acc_fd = np.diff(ret.com, n=2, axis=0) / dt**2
    zmp_fd = ret.com[1:-1] - acc_fd / omega2
    np.testing.assert_allclose(zmp_fd, ret.zmp[1:-1], atol=2e-3)  # [m]
    assert np.abs(acc_fd).max() < 1.0  # [m/s^2]
    p, v = seg.com_at((t - seg.t0) / seg.duration)
    _, v_next = seg.com_at((t + dt - seg.t0) / seg.duration)
    a = (v_next[:2] - v[:2]) / dt
    np.testing.assert_allclose(ret.zmp[0], p[:2] + seg.stance_foot - a / omega2, atol=1e-9)
    feet = np.stack([seg.stance_foot[:2], seg.swing_start[:2]])
    assert (ret.zmp[:, 1] <= feet[:, 1].max() + 0.01).all()  # at most 1 cm past a sole centre
    assert (ret.zmp[:, 1] >= feet[:, 1].min() - 0.01).all()


def test_repeated_estops_during_starts_leave_the_feet_where_they_stood():
    """Four E-STOPs 0.42-0.70 s into a start, each followed by a reset and a new start, on the
    realistic plant (the plant's truth judged). Before the capture-point return the first
    stop slid a sole 17-24 mm inward, each next one 4-37 mm more, and the 7th start fell; the
    returns saturated the controller's torque clip for 39-485 ms (LIMIT latched)."""
    exo = _started("realistic")
    for k, at in enumerate((420, 600, 520, 700)):
        if k:
            exo.command("start")
        before = exo.plant.ground_truth().sole_pos.copy()
        for _ in range(at):
            exo.tick()
        exo.command("estop")
        clipped = 0
        for _ in range(3000):
            s = exo.tick()
            clipped += exo.ctl.limited
            if s.mode == "standing":
                break
        assert s.mode == "standing" and not s.faults & (Fault.FALL | Fault.LIMIT), (k, s.mode)
        assert clipped == 0, (k, clipped)  # [ticks]
        moved = np.abs(exo.plant.ground_truth().sole_pos - before).max()
        assert moved < 3e-3, (k, moved)  # [m]
        exo.command("reset")
        exo.tick()
