"""A device that stands holds its posture: the realistic plant idle for 10 s.

Until ``ControllerConfig.standing_moment_length`` the double-support law shared the body's
rolling moment between the soles by the static ratio (each sole's CoP at the CoM's ground
point, 11 cm outside it): on the realistic plant's soft gains the soles rolled onto their
edges within seconds (default profile, 10 s idle: the right ankle roll 0.2 rad off, the CoM
19 mm off its target, and growing; after a minute's stand the walk fell). The ideal
controller's stiff gains hid it.
"""

import numpy as np
import pytest

from sim.exoskeleton import SimulatedExoskeleton
from sim.model import build_model
from sim.plant_presets import plant_options
from sim.profile import load_profile


@pytest.mark.parametrize("delay", [0.0, 0.005])
def test_the_realistic_plant_stands_10_s_without_drifting(delay):
    nominal = build_model(load_profile("default"))
    exo = SimulatedExoskeleton(nominal, controller_model=nominal,
                               plant_options=plant_options("realistic", delay=delay))
    exo.tick()
    q0 = exo.plant.ground_truth().q[7:].copy()
    target = exo.ctl.targets.y[:3].copy()
    for _ in range(10_000):
        s = exo.tick()
    assert s.mode == "idle" and not s.faults
    q = exo.plant.ground_truth().q[7:]
    assert np.abs(q - q0).max() < 0.03  # every joint within 30 mrad of where it stood [rad]
    assert np.abs(exo.ctl.y_act[:3] - exo.ctl.targets.y[:3]).max() < 0.003  # CoM within 3 mm
    assert np.allclose(exo.ctl.targets.y[:3], target)  # the target itself held still
