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
    exo = _started("ideal")
    for _ in range(400):
        exo.tick()
    ctl, t = exo.ctl, exo._meas.t
    seg = ctl.segment
    ret = return_to_stand(exo.gait, ctl.plan, seg, t)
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
