"""30 s DDPC walks do not drift sideways (default plant, nominal model, 0.15 m steps).

Without the lateral re-centring (:mod:`core.recentre`) the measured CoM leaves the reference
by 4-6 cm within 5 steps and stays at the controller's 5 cm clip; with it, each step's mean
lateral offset stays within about a centimetre, as the nominal gait's does (0-7 mm).
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def g_model():
    from sim.model import build_model
    from sim.plant_presets import plant_options
    from sim.profile import load_profile
    from store.fitting import FitSpec
    from store.pipeline import collect_and_fit

    profile = load_profile("default")
    return collect_and_fit(profile, FitSpec(), plant_options=plant_options("realistic"),
                           controller_model=build_model(profile)).model


def _walk(model, recentring, duration: float) -> list[float]:
    """Per-step mean of the measured-minus-reference CoM y (stance frame) [m]."""
    from core.ddpc_hook import DdpcHook
    from core.planners import hyper_for
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.gait_library import nominal_gait
    from sim.model import build_model
    from sim.plant_presets import plant_options
    from sim.profile import load_profile
    from sim.walk_session import SessionConfig, walk_session

    nominal = build_model(load_profile("default"))
    exo = SimulatedExoskeleton(nominal, controller_model=nominal,
                               config=ExoConfig(step_length=0.15, duration=1.0),
                               plant_options=plant_options("realistic"))
    gait = nominal_gait(nominal, 0.15, 1.0).reference
    hp = hyper_for(model.t_ini, model.horizon, 0.02, model.samples)
    hook = DdpcHook(gait, hp, model=model, recentring=recentring)
    per: dict[int, list[float]] = {}

    def on_tick(s) -> None:
        hook.observe(s)
        if s.mode == "walking" and s.step_index >= 2 and s.seq % 10 == 0:
            e = hook._lateral_error(s)
            if np.isfinite(e):
                per.setdefault(s.step_index, []).append(e)

    metrics = walk_session(exo, SessionConfig(duration=duration), hook, on_tick)
    assert not metrics.fell
    return [float(np.mean(per[k])) for k in sorted(per)]


def test_30_s_walk_does_not_drift_sideways(g_model):
    from core.recentre import DEFAULT_RECENTRING

    free = _walk(g_model, None, 12.0)
    held = _walk(g_model, DEFAULT_RECENTRING, 30.0)
    assert max(free) > 0.03  # without it: centimetres sideways within a few steps
    assert len(held) >= 25
    assert np.abs(held).max() < 0.02
    assert abs(float(np.mean(held[-10:]))) < 0.01  # no drift at the end of 30 s
