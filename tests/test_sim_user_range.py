"""The device's whole user range: every user of 1.50-1.90 m and 40-90 kg walks the nominal gait.

Fast tests check the gait generator (posture, largest feasible step) over the range corners;
the slow grid walks 11 s for each corner and step length. Before the fixes a 1.90 m / 90 kg
user fell at 4.2 s at 0.12 m steps (the stance sole rolled over its inner edge while the phase
waited for 15 % of the weight on the landing sole) and a 1.50 m / 40 kg user had no feasible
0.15 m step (ankle dorsiflexion beyond its limit).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import ModelError
from sim.controller_config import ControllerConfig
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.gait_library import COM_DROP, ZMP_OFFSET_X, gait_config_for, generate
from sim.model import build_model, standing_com
from sim.plant_options import PlantOptions
from sim.profile import load_profile, profile_from_dict
from sim.walk_session import SessionConfig, walk_session

CORNERS = [(1.50, 40.0), (1.50, 90.0), (1.90, 40.0), (1.90, 90.0)]
REALISTIC_STEP_MEAN_TOL = 0.02
"""Mean full step within 2 cm of the commanded one on the realistic plant [m] (the tuning
models' means at 5 ms: 96.6-97.7 mm at 0.10 m, 145.2-149.7 mm at 0.15 m)."""
REALISTIC_HEADING_TOL = np.radians(15.0)
"""Heading after 11 s within 15 deg on the realistic plant [rad]."""


def _model(height: float, mass: float, tmp_path):
    profile = profile_from_dict({"name": f"u{height:.2f}_{mass:g}", "height": height,
                                 "mass": mass})
    return build_model(profile, cache_dir=tmp_path)


def test_default_user_keeps_its_gait_settings_exactly(tmp_path):
    model = build_model(load_profile("default"), cache_dir=tmp_path)
    cfg = gait_config_for(model, 0.12)
    assert cfg.zmp_offset_x == ZMP_OFFSET_X == -0.03
    assert cfg.com_height == pytest.approx(float(standing_com(model)[2]) - COM_DROP, abs=1e-12)


@pytest.mark.parametrize(("height", "mass"), CORNERS)
def test_posture_scales_with_the_user(height, mass, tmp_path):
    """0.10-0.15 m steps are feasible in about the default user's posture."""
    reference = build_model(load_profile("default"), cache_dir=tmp_path)
    model = _model(height, mass, tmp_path)
    for length in (0.10, 0.15):
        default = generate(reference, length).joints
        joints = generate(model, length).joints  # raises ModelError when infeasible
        ankle, knee = joints[:, [4, 10]], joints[:, [3, 9]]
        assert ankle.min() > model.lower_limits[4] + 0.015  # margin to the ankle stop
        assert abs(ankle.min() - default[:, [4, 10]].min()) < 0.04
        assert abs(knee.min() - default[:, [3, 9]].min()) < 0.05
        assert joints[:, [2, 8]].max() < model.upper_limits[2] - 0.035  # hip extension


def _largest_step(model) -> float:
    lo, hi = 0.15, 0.25
    while hi - lo > 0.005:
        mid = 0.5 * (lo + hi)
        try:
            generate(model, mid)
            lo = mid
        except ModelError:
            hi = mid
    return lo


def test_largest_feasible_step_is_about_02_m(tmp_path):
    """The paper's device: "the largest kinematically feasible step length ... < 0.2 m"."""
    default = _largest_step(build_model(load_profile("default"), cache_dir=tmp_path))
    assert 0.19 <= default <= 0.21
    short, tall = (_largest_step(_model(h, m, tmp_path)) for h, m in ((1.5, 40.0), (1.9, 90.0)))
    assert 0.155 <= short < default < tall <= 0.23
    with pytest.raises(ModelError, match="r_hip_pitch"):
        generate(build_model(load_profile("default"), cache_dir=tmp_path), 0.22)


GRID = [(h, m, length) for h in (1.50, 1.70, 1.90) for m in (40.0, 65.0, 90.0)
        for length in (0.10, 0.15)] + [(1.90, 90.0, 0.12)]


@pytest.mark.slow
@pytest.mark.parametrize(("height", "mass", "length"), GRID)
def test_every_user_of_the_range_walks_11_s(height, mass, length, tmp_path):
    # The ideal plant with the controller's defaults (switch at foot strike, 5 % of the
    # weight): the ideal plant's preset keeps its first tuning (15 %) for today's walks.
    exo = SimulatedExoskeleton(_model(height, mass, tmp_path),
                               config=ExoConfig(step_length=length),
                               plant_options=PlantOptions(), controller_config=ControllerConfig())
    along = []  # each step along the walking direction: the landed sole's heading

    def on_tick(state):
        if exo.ctl.touchdown:
            st, x_axis = state.stance, exo.ctl.anchor.rotation[:2, 0]
            feet = (state.foot_l, state.foot_r)
            along.append(float((feet[st][:2] - feet[1 - st][:2]) @ x_axis))

    m = walk_session(exo, SessionConfig(duration=11.0), on_tick=on_tick)
    heading = float(np.arctan2(exo.ctl.anchor.rotation[1, 0], exo.ctl.anchor.rotation[0, 0]))
    full = [a for a, (_, is_full) in zip(along, exo.touchdowns, strict=True) if is_full]
    print(json.dumps({"height": height, "mass": mass, "step": length, **m.as_dict(),
                      "full_step_min": min(full), "full_step_max": max(full),
                      "heading_deg": np.degrees(heading)}))
    assert not m.fell and m.time_walked == pytest.approx(11.0)
    assert m.steps == 9
    assert np.allclose(full, length, atol=0.002)  # every full step, along the heading
    assert abs(heading) < 0.035  # it walks straight on (within 2 deg)
    assert m.tracking_error < 1e-4  # the default user's: 6e-6 (0.12 m steps)


_REALISTIC_MISSES = {
    (1.90, 90.0, 0.15): "measured: falls after 6 touchdowns (session 5, h10); before it, its "
                        "knee and ankle-roll drives cut 600-645 ms (LIMIT latches): the drives "
                        "cannot carry this user at this step (session 10)",
    (1.90, 90.0, 0.12): "measured: 10 touchdowns, one more than the plan's 9, since the ZMP "
                        "split of the double support (08a1e29; walks 11 s, heading -1.2 deg "
                        "against -3.8 before, full steps 112-121 mm against 104-131); its knee "
                        "and ankle-roll drives cut 264-443 ms (LIMIT latches, session 10)",
}
"""(1.90, 90, 0.12) was a miss too (10 touchdowns, one more than the plan's 9) until dfb3f45 made
the nominal plan translation invariant: since then 9 touchdowns, full steps 104-131 mm, heading
-3.8 deg, tracking error 4.0e-3 (session 7)."""
REALISTIC_GRID = [
    pytest.param(*case, marks=pytest.mark.xfail(strict=True, reason=_REALISTIC_MISSES[case]))
    if case in _REALISTIC_MISSES else case for case in GRID]
"""Measured in session 5 (h10): (1.50, 40, 0.10) heading -8.3 deg, full steps 66-130 mm;
(1.50, 90, 0.15) -1.9 deg, 140-154 mm; (1.70, 65, 0.15) -6.0 deg, mean 146.3 mm;
(1.90, 40, 0.10) -11.7 deg, 52-140 mm; (1.90, 90, 0.10) -3.4 deg, mean 98.1 mm;
(1.50, 40, 0.15) -8.7 deg, mean 146.0 mm; (1.90, 65, 0.15) -9.2 deg, mean 145.6 mm;
(1.70, 90, 0.15) -2.8 deg, mean 147.4 mm; (1.90, 90, 0.12) walks, 10 touchdowns;
(1.90, 90, 0.15) fell. The other 9 cases were not run."""


@pytest.mark.slow
@pytest.mark.parametrize(("height", "mass", "length"), REALISTIC_GRID)
def test_every_user_of_the_range_walks_11_s_on_the_realistic_plant(height, mass, length,
                                                                    tmp_path):
    """The default plant (sensing, actuation, contact) with its controller: judged on the
    plant's truth. The bounds are the realistic plant's, looser than the ideal plant's:
    with ground friction 0.7 on a soft contact the soles yaw a little at each step, so the
    walk turns (a real turn: the estimator's yaw follows it), and the steps scatter."""
    from sim.plant_presets import plant_options

    exo = SimulatedExoskeleton(_model(height, mass, tmp_path),
                               config=ExoConfig(step_length=length),
                               plant_options=plant_options("realistic"))
    m = walk_session(exo, SessionConfig(duration=11.0))
    truth = exo.plant.ground_truth()
    x, y, z, w = truth.q[3:7]
    heading = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    full = [a for a, is_full in exo.touchdowns if is_full]  # the truth's step lengths
    print(json.dumps({"height": height, "mass": mass, "step": length, **m.as_dict(),
                      "full_step_min": min(full), "full_step_max": max(full),
                      "heading_deg": np.degrees(heading)}))
    assert not m.fell and m.time_walked == pytest.approx(11.0)
    assert m.steps == 9
    assert abs(m.step_length_mean - length) < REALISTIC_STEP_MEAN_TOL
    assert abs(heading) < REALISTIC_HEADING_TOL
