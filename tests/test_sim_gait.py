"""Walk plans, the ZMP preview servo and the Bezier gait library."""

import itertools

import numpy as np
import pytest

from core.bezier import bezier_eval
from core.errors import ConfigError, DataError, ModelError
from core.types import LEFT, RIGHT
from sim.gait import (
    DOUBLE,
    SINGLE,
    GaitConfig,
    blend_weight,
    plan_walk,
    stopping_schedule,
    swing_height,
    walking_schedule,
)
from sim.gait_library import COM_DROP, clear_cache, generate, nominal_gait
from sim.model import build_model, standing_com
from sim.profile import load_profile
from sim.zmp_preview import PreviewConfig, plan_com, preview_gains

FEET = np.array([[0.0, 0.11], [0.0, -0.11]])


@pytest.fixture(scope="module")
def model():
    return build_model(load_profile("default"))


def test_preview_tracks_a_zmp_step_and_settles_on_it():
    cfg = PreviewConfig(com_height=0.8)
    p = np.zeros(6000)
    p[2000:] = 0.1
    plan = plan_com(p, cfg)
    # The cart-table ZMP follows the reference and the CoM comes to rest over it.
    assert abs(plan.zmp[-1] - 0.1) < 1e-6
    assert abs(plan.pos[-1] - 0.1) < 1e-6
    assert abs(plan.vel[-1]) < 1e-6
    # Preview: the CoM starts moving before the ZMP step (anticipation), never overshoots much.
    assert plan.pos[1999] > 0.01
    assert plan.pos.max() < 0.1 + 0.005
    # Output equation holds sample by sample: p = c - z/g c_ddot.
    assert np.allclose(plan.zmp, plan.pos - 0.8 / 9.81 * plan.acc, atol=1e-12)


@pytest.mark.parametrize("where", [0.0, 1.0, 7.0, -30.0])
def test_preview_at_rest_stays_at_rest_wherever_it_stands(where):
    # A cart-table at rest on a constant ZMP has nothing to do: the CoM stays put. The servo's
    # error integral starts at 0, consistent only near the origin: before planning about the
    # first sample, 7 m from the origin this plan moved the CoM 21 mm at up to 0.19 m/s.
    cfg = PreviewConfig(com_height=0.82, preview_time=1.6)
    plan = plan_com(np.full(3000, where), cfg, np.array([where, 0.0, 0.0]))
    assert np.abs(plan.pos - where).max() < 1e-9
    assert np.abs(plan.vel).max() < 1e-9


@pytest.mark.parametrize("reference", ["fast", "per-sample loop"])
def test_preview_plan_is_the_same_wherever_the_walk_is(reference):
    from sim.zmp_preview import plan_com_reference

    planner = plan_com if reference == "fast" else plan_com_reference
    cfg = PreviewConfig(com_height=0.82, preview_time=1.6)
    p = np.repeat(np.arange(8) * 0.12, 1000)  # a ZMP stepping forward 0.12 m each second
    x0 = np.array([0.05, 0.12, 0.0])  # continuing a walk: moving forward
    here = planner(p, cfg, x0)
    shift = 9.4  # about 80 s of walking at 0.12 m/s
    there = planner(p + shift, cfg, x0 + np.array([shift, 0.0, 0.0]))
    assert np.abs(there.pos - shift - here.pos).max() < 1e-9
    assert np.abs(there.vel - here.vel).max() < 1e-9
    assert np.abs(there.zmp - shift - here.zmp).max() < 1e-9


def test_preview_gains_are_cached_and_validated():
    assert preview_gains(PreviewConfig()) is preview_gains(PreviewConfig())
    with pytest.raises(ConfigError, match="com_height"):
        PreviewConfig(com_height=-1.0)
    with pytest.raises(DataError):
        plan_com(np.array([np.nan, 0.0]), PreviewConfig())


def test_walking_schedule_footholds():
    cfg = GaitConfig(step_length=0.12, step_width=0.22)
    specs = walking_schedule(cfg, FEET, 4, LEFT)
    kinds = [s.kind for s in specs]
    assert kinds == [DOUBLE, SINGLE, SINGLE, SINGLE, SINGLE, SINGLE, DOUBLE]
    assert [s.stance for s in specs[1:6]] == [LEFT, RIGHT, LEFT, RIGHT, LEFT]
    # Half first step, then full steps of 0.12 ahead of the stance foot, closing beside.
    xs = [float(s.swing_target[0]) for s in specs[1:6]]
    assert xs == pytest.approx([0.06, 0.18, 0.30, 0.42, 0.42])
    assert specs[5].swing_target[1] == pytest.approx(-0.11)
    with pytest.raises(DataError):
        walking_schedule(cfg, FEET, 0, LEFT)


def test_plan_is_continuous_and_relative_to_each_stance_foot():
    cfg = GaitConfig(step_length=0.15, step_width=0.22, com_height=0.8)
    plan = plan_walk(cfg, walking_schedule(cfg, FEET, 6, LEFT), FEET)
    segs = plan.segments
    for a, b in itertools.pairwise(segs):
        # World CoM continuous at each boundary (rel. CoM + its foothold).
        end = a.com[-1, :2] + a.stance_foot
        start = b.com[0, :2] + b.stance_foot
        assert np.allclose(end, start, atol=2e-4)
        assert b.t0 == pytest.approx(a.t0 + a.duration)
    # Steady steps: the CoM crosses the stance foot mid-step, from -L/2 to +L/2 roughly.
    mid = segs[4]
    assert mid.kind == SINGLE
    assert mid.com[0, 0] < -0.05 and mid.com[-1, 0] > 0.05
    assert np.all(mid.com[:, 2] == 0.8)
    # It ends at rest between the feet.
    assert np.linalg.norm(plan.com_vel[-1]) < 0.01
    assert abs(plan.com[-1, 1]) < 0.01


def test_stopping_schedule_closes_beside_the_stance_foot():
    cfg = GaitConfig()
    feet = np.array([[0.3, 0.11], [0.18, -0.11]])
    close, ds = stopping_schedule(cfg, feet, LEFT)
    assert close.kind == SINGLE and ds.kind == DOUBLE
    assert close.swing_target == pytest.approx([0.3, -0.11])
    assert ds.stance == RIGHT


def test_swing_height_lifts_and_lands_with_the_landing_speed():
    cfg = GaitConfig(swing_height=0.045, landing_speed=0.1, duration=1.0)
    assert swing_height(cfg, 0.0) == (0.0, 0.0)
    z1, zd1 = swing_height(cfg, 1.0)
    assert z1 == pytest.approx(0.0) and zd1 == pytest.approx(-0.1)
    assert swing_height(cfg, 0.5)[0] == pytest.approx(0.045 + 0.1 * 0.125)
    assert blend_weight(0.0) == (0.0, 0.0) and blend_weight(1.0)[0] == pytest.approx(1.0)
    assert blend_weight(0.5)[0] == pytest.approx(0.5)


def test_gait_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="step_length"):
        GaitConfig(step_length=0.5)
    with pytest.raises(ConfigError, match="first_stance"):
        GaitConfig(first_stance=3)


def test_generated_gait_is_a_feasible_periodic_bezier_step(model):
    gait = generate(model, 0.15)
    ref = gait.reference
    assert ref.alpha_com.shape == (3, 8) and ref.alpha_swing.shape == (3, 8)
    assert ref.step_length == 0.15 and ref.step_width == pytest.approx(0.22)
    assert ref.com_height == pytest.approx(standing_com(model)[2] - COM_DROP)
    assert gait.fit_error < 1e-4
    # The swing sole goes from lambda behind to lambda ahead on the ground, lifted mid-step.
    assert bezier_eval(ref.alpha_swing, 0.0) == pytest.approx([-0.15, -0.22, 0.0], abs=2e-4)
    assert bezier_eval(ref.alpha_swing, 1.0) == pytest.approx([0.15, -0.22, 0.0], abs=2e-4)
    assert bezier_eval(ref.alpha_swing, 0.5)[2] > 0.04
    # Pelvis upright and swing sole flat within the fit error.
    assert np.abs(bezier_eval(ref.alpha_pelvis, np.linspace(0, 1, 11))).max() < 1e-4
    # Every joint stays inside its limits, knees bent.
    assert np.all(gait.joints >= model.lower_limits) and np.all(gait.joints <= model.upper_limits)
    assert gait.joints[:, [3, 9]].min() > 0.3
    # Right stance is the mirror image.
    assert ref.com(RIGHT, 0.3)[1] == pytest.approx(-ref.com(LEFT, 0.3)[1])


def test_gait_library_caches_and_rejects_out_of_range(model):
    clear_cache()
    a = nominal_gait(model, 0.12)
    assert nominal_gait(model, 0.12) is a
    with pytest.raises(ConfigError, match="step length"):
        nominal_gait(model, 0.4)


def test_infeasible_step_is_reported_as_model_error(model, monkeypatch):
    import sim.gait_library as gl

    monkeypatch.setattr(gl, "COM_DROP", -0.05)  # CoM above the standing height: out of reach
    with pytest.raises(ModelError, match="infeasible"):
        gl.generate(model, 0.12)


def test_walk_plan_steady_step_matches_the_bezier_reference(model):
    """The nominal run tracks the walk plan; its steady step is the fitted Bezier step."""
    from sim.exoskeleton import SimulatedExoskeleton

    exo = SimulatedExoskeleton(model)
    ref = exo.gait_reference
    from sim.gait_library import periodic_step

    seg = periodic_step(exo.gait)
    taus = np.linspace(0.0, 1.0, 21)
    com_plan = np.array([seg.com_at(float(t))[0] for t in taus])
    assert np.abs(ref.com(LEFT, taus) - com_plan).max() < 1e-4
    assert ref.step_length == exo.gait.step_length


@pytest.mark.parametrize("x0", [None, np.array([0.02, 0.1, -0.3])])
def test_block_recursion_equals_the_per_sample_loop(x0):
    from sim.zmp_preview import plan_com_reference

    cfg = PreviewConfig(com_height=0.8)
    p = np.repeat(np.random.default_rng(0).uniform(-0.1, 0.1, 12), 1000)[:11987]
    fast, ref = plan_com(p, cfg, x0), plan_com_reference(p, cfg, x0)
    for name in ("pos", "vel", "acc", "zmp"):
        assert np.abs(getattr(fast, name) - getattr(ref, name)).max() < 1e-11


def test_a_start_blends_the_com_from_its_height_above_the_stance_sole(model):
    # The realistic plant's leg odometry drifts in z (2.4-3.0 cm on the soles after two 10 s
    # walks): the start plan blended the CoM target from its height above z = 0, a jump of that
    # drift at the first tick of the walk. Shifted here by hand on the ideal plant.
    from sim.exoskeleton import SimulatedExoskeleton

    exo = SimulatedExoskeleton(model)
    exo.tick()
    m = exo._meas  # what the controller reads at the start
    height = float(m.com[2] - m.sole_pos[exo.gait.first_stance, 2])
    m.com[2] += 0.03
    m.sole_pos[:, 2] += 0.03
    exo.command("start")
    first = exo.ctl.plan.segments[0]
    assert first.stance == exo.gait.first_stance
    assert first.com[0, 2] == pytest.approx(height, abs=1e-9)
