"""The 1 kHz fast paths equal their reference functions exactly (same arithmetic).

``OutputKinematics`` (controller) against ``world_targets`` / ``task_velocities`` /
``actual_outputs`` (used by the gait library), ``segment_com`` against ``Segment.com_at``,
``DifferencedRate`` against the plain low-pass formula, and the sole-contact read with and
without given sole centres.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from core.errors import ConfigError
from sim.contact import SoleContacts
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.rate_filter import DifferencedRate
from sim.tasks import (
    OutputKinematics,
    actual_outputs,
    segment_com,
    task_velocities,
    world_targets,
)


@pytest.fixture(scope="module")
def walking():
    """An exoskeleton 0.6 s into a single-support step (seeded, deterministic)."""
    exo = SimulatedExoskeleton("default", config=ExoConfig(step_length=0.12))
    exo.command("start")
    while not (exo.ctl.segment.kind == "single" and exo.ctl.phase > 0.6):
        exo.tick()
    return exo


def _anchor(rng) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, rng.uniform(-3, 3)), rng.normal(0, 0.3, 3))


@pytest.mark.parametrize("rolled", [False, True])
def test_targets_equal_world_targets_and_task_velocities(rolled):
    rng = np.random.default_rng(4)
    kin = OutputKinematics()
    v_fast, v_ref = np.zeros(18), np.zeros(18)
    for _ in range(50):
        anchor = _anchor(rng)
        y, yd = rng.normal(0, 0.2, 12), rng.normal(0, 0.5, 12)
        if not rolled:
            y[3:6] = y[9:12] = 0.0
        kin.targets(anchor, y, yd, v_fast)
        M_sw, com, R_p = world_targets(anchor, y)
        task_velocities(v_ref, anchor, M_sw, yd)
        assert np.array_equal(kin.M_swing.homogeneous, M_sw.homogeneous)
        assert np.array_equal(kin.com, com) and np.array_equal(kin.R_pelvis, R_p)
        assert np.array_equal(v_fast, v_ref)


def test_actual_outputs_fast_path_equals_reference():
    rng = np.random.default_rng(5)
    kin = OutputKinematics()
    fast, ref = np.zeros(12), np.zeros(12)
    for _ in range(50):
        anchor, M_p, M_sw = _anchor(rng), pin.SE3.Random(), pin.SE3.Random()
        com = rng.normal(0, 0.5, 3)
        kin.actual_outputs(fast, anchor.rotation.T, anchor.translation, com, M_p.rotation, M_sw)
        actual_outputs(ref, anchor, com, M_p, M_sw)
        assert np.array_equal(fast, ref)


def test_segment_com_equals_com_at(walking):
    seg = walking.ctl.plan.segments[2]
    for tau in (-0.5, 0.0, 1e-9, 0.123456, 0.5, 0.999999, 1.0, 2.0):
        pos, vel = seg.com_at(tau)
        fast_pos, fast_vel = segment_com(seg, tau)
        assert np.array_equal(np.array(fast_pos), pos) and np.array_equal(np.array(fast_vel), vel)


def test_differenced_rate_exact_values():
    f = DifferencedRate(2, dt=0.5, time_constant=0.5)  # gain a = 0.5
    f.restart(np.array([1.0, 2.0]))
    assert np.array_equal(f.update(np.array([2.0, 2.0])), [1.0, 0.0])  # 0.5 * (2 - 0)
    assert np.array_equal(f.update(np.array([2.0, 3.0])), [0.5, 1.0])  # 1 + 0.5 (0 - 1)
    assert np.array_equal(f.prev, [2.0, 3.0])
    plain = DifferencedRate(1, dt=0.1, time_constant=0.0)
    plain.restart(np.zeros(1))
    assert plain.update(np.array([0.3]))[0] == pytest.approx(3.0, abs=1e-15)
    with pytest.raises(ConfigError, match="dt > 0"):
        DifferencedRate(3, dt=0.0, time_constant=0.01)


def test_sole_contacts_read_own_centres_or_given_ones(walking):
    m, d = walking.plant.mj_model, walking.plant.data
    mujoco.mj_forward(m, d)
    sites = ("l_sole", "r_sole")
    own = SoleContacts(m, ("l_sole_geom", "r_sole_geom"), sole_sites=sites)
    given = SoleContacts(m, ("l_sole_geom", "r_sole_geom"))
    own.read(d)
    given.read(d, d.site_xpos[[m.site(s).id for s in sites], :2])
    assert np.array_equal(own.force, given.force) and np.array_equal(own.cop, given.cop)
    swing = int(np.argmin(own.normal))  # unloaded in single support: CoP at its centre
    assert own.normal[swing] < 1.0
    assert np.array_equal(own.cop[swing], d.site_xpos[m.site(sites[swing]).id, :2])
    with pytest.raises(ConfigError, match="needs sole_xy"):
        given.read(d)


def test_measurement_copies_keep_their_views_consistent(walking):
    import copy
    import pickle

    m = walking.plant.ground_truth()
    for dup in (copy.deepcopy(m), pickle.loads(pickle.dumps(m))):
        dup.com[:] = m.com + 1.0
        dup.refresh_relative()
        assert np.array_equal(dup.eta.reshape(2, 3), dup.com - dup.sole_pos)
        assert np.shares_memory(dup.sole_rot9, dup.sole_rot)
        assert np.array_equal(m.eta.reshape(2, 3), m.com - m.sole_pos)  # original untouched
