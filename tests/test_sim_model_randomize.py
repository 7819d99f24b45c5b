"""Randomized user models (paper V-A): total mass fixed, standing CoM x spread."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import ConfigError
from sim.model import build_model, standing_com_offset
from sim.profile import load_profile
from sim.randomize import ModelRandomization, standing_com_x_samples


def test_randomization_keeps_every_mass(tmp_path):
    p = load_profile("default")
    nominal = build_model(p, cache_dir=tmp_path)
    rand = build_model(p, ModelRandomization(seed=4), cache_dir=tmp_path)
    np.testing.assert_array_equal(nominal.mj_model.body_mass, rand.mj_model.body_mass)
    assert rand.total_mass == nominal.total_mass
    assert not np.allclose(nominal.mj_model.body_ipos, rand.mj_model.body_ipos)
    assert not np.allclose(nominal.mj_model.body_inertia, rand.mj_model.body_inertia)
    assert rand.mjcf_path != nominal.mjcf_path


def test_same_seed_same_model():
    a = ModelRandomization(seed=12).perturbations()
    b = ModelRandomization(seed=12).perturbations()
    c = ModelRandomization(seed=13).perturbations()
    for key in a:
        np.testing.assert_array_equal(a[key][0], b[key][0])
    assert any(not np.array_equal(a[k][0], c[k][0]) for k in a)


def test_fifty_models_spread_like_the_paper():
    xs = standing_com_x_samples(load_profile("default"), seeds=range(50))
    assert xs.shape == (50,)
    assert 0.014 <= xs.max() - xs.min() <= 0.018  # paper: -0.122 .. -0.106, 1.6 cm
    assert xs.min() >= -0.124 and xs.max() <= -0.104
    nominal = standing_com_offset(load_profile("default"))[0]
    assert abs(np.median(xs) - nominal) < 0.004


def test_zero_randomization_is_nominal(tmp_path):
    p = load_profile("default")
    zero = ModelRandomization(seed=1, com_shift_x=0.0, com_shift_yz=0.0, inertia_scale=0.0)
    np.testing.assert_allclose(
        standing_com_offset(p, zero, tmp_path), standing_com_offset(p, None, tmp_path), atol=1e-15
    )


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [({"seed": -1}, "seed must be an int"), ({"seed": 0, "inertia_scale": 1.5}, "inertia_scale")],
)
def test_bad_randomization(kwargs, needle):
    with pytest.raises(ConfigError, match=needle):
        ModelRandomization(**kwargs)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 17, 42])
def test_randomized_plant_walks_with_the_nominal_controller(seed, tmp_path):
    from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
    from sim.walk_session import SessionConfig, walk_session

    p = load_profile("default")
    nominal = build_model(p, cache_dir=tmp_path)
    plant_model = build_model(p, ModelRandomization(seed), cache_dir=tmp_path)
    exo = SimulatedExoskeleton(plant_model, controller_model=nominal,
                               config=ExoConfig(step_length=0.12))
    assert exo.ctl is not None and exo.model is plant_model
    metrics = walk_session(exo, SessionConfig(duration=5.0))
    assert not metrics.fell and metrics.time_walked == pytest.approx(5.0)
    assert metrics.steps >= 3
