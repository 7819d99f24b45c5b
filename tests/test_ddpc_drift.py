"""DDPC walks do not drift sideways: the lateral re-centring (:mod:`core.recentre`).

Measured where the re-centring was chosen (h11, docs/coupling.md): the sensing-only realistic
plant (``sim.plant_presets.realistic_sensing_only``, the default until 0c00472), nominal
model, 0.15 m steps, pinv G with ridge 1e-8. Without the re-centring the measured CoM left
the reference by 4-6 cm within 5 steps and stayed at the controller's 5 cm clip; with it each
step's mean lateral offset stayed within 14 mm over 30 s. On today's default plant (mechanics
in the preset) with the default ridge 1e-4, a 12 s walk *without* it stayed within 8.4 mm
(h11, one walk): there the 30 s walk with the defaults is checked on its own. Since dfb3f45
(the nominal plan made translation invariant) the free walk on the sensing-only plant stays
within 15.6 mm in 12 s.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def _g(options, ridge: float):
    from sim.model import build_model
    from sim.profile import load_profile
    from store.fitting import FitSpec
    from store.pipeline import collect_and_fit

    profile = load_profile("default")
    return collect_and_fit(profile, FitSpec(ridge=ridge), plant_options=options,
                           controller_model=build_model(profile)).model


def _walk(model, options, recentring, duration: float) -> list[float]:
    """Per-step mean of the measured-minus-reference CoM y (stance frame) [m]."""
    from core.ddpc_hook import DdpcHook
    from core.planners import hyper_for
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.gait_library import nominal_gait
    from sim.model import build_model
    from sim.profile import load_profile
    from sim.walk_session import SessionConfig, walk_session

    nominal = build_model(load_profile("default"))
    exo = SimulatedExoskeleton(nominal, controller_model=nominal,
                               config=ExoConfig(step_length=0.15, duration=1.0),
                               plant_options=options)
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


def test_recentring_bounds_the_drift_where_it_was_measured():
    from core.recentre import DEFAULT_RECENTRING
    from sim.plant_presets import realistic_sensing_only

    options = realistic_sensing_only()
    model = _g(options, 1e-8)
    free = _walk(model, options, None, 12.0)
    held = _walk(model, options, DEFAULT_RECENTRING, 30.0)
    # Without it the CoM left the reference by 4-6 cm within 5 steps until dfb3f45; since the
    # nominal plan no longer carries the preview servo's transient, 15.6 mm within 12 s. Printed
    # as evidence, not asserted: the re-centring's bound below is what this test guards.
    print("without re-centring, per-step lateral offset [mm]:", np.round(np.array(free) * 1e3, 1))
    print("with it, last 10 steps [mm]:", np.round(np.array(held[-10:]) * 1e3, 1))
    assert len(held) >= 25
    assert np.abs(held).max() < 0.02
    assert abs(float(np.mean(held[-10:]))) < 0.01  # no drift at the end of 30 s


def test_30_s_walk_on_the_default_plant_does_not_drift():
    """Missed at 662e405 (the last step's offset 23.9 mm > 20 mm, a strict xfail); met since
    the collections excite by default (890814a: the 2 mm CoM-target excitation and the step
    spread in G's data)."""
    from core.recentre import DEFAULT_RECENTRING
    from sim.plant_presets import plant_options
    from store.fitting import FitSpec

    options = plant_options("realistic")
    held = _walk(_g(options, FitSpec().ridge), options, DEFAULT_RECENTRING, 30.0)
    print("lateral offset of the last 10 steps [mm]:", np.round(np.array(held[-10:]) * 1e3, 1))
    assert len(held) >= 25
    assert np.abs(held[-10:]).max() < 0.02
    assert abs(float(np.mean(held[-10:]))) < 0.01
