"""Excitation of the collection walks (sim.excitation): settings, the signal, the walk."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import ConfigError
from sim.excitation import NO_EXCITATION, Excitation


def test_settings_round_trip_through_toml_and_reject_bad_values(tmp_path):
    exc = Excitation(com_amplitude=0.003, band=(0.3, 1.5), components=8, step_spread=0.02,
                     step_every=3, seed=5)
    assert Excitation.from_dict(exc.as_dict()) == exc
    path = tmp_path / "exc.toml"
    path.write_text("[excitation]\ncom_amplitude = 0.003\nband = [0.3, 1.5]\ncomponents = 8\n"
                    "step_spread = 0.02\nstep_every = 3\nseed = 5\n")
    assert Excitation.from_toml(path) == exc
    assert not Excitation().active and exc.active
    for bad in ({"com_amplitude": 0.05}, {"band": (2.0, 1.0)}, {"components": 0},
                {"step_spread": 0.2}, {"step_every": 0}):
        with pytest.raises(ConfigError):
            Excitation(**bad)
    with pytest.raises(ConfigError, match="unknown excitation settings"):
        Excitation.from_dict({"amplitude": 0.01})
    with pytest.raises(ConfigError, match="cannot read"):
        Excitation.from_toml(tmp_path / "missing.toml")


def test_perturbation_is_band_limited_with_the_rms_asked_and_its_exact_rate():
    exc = Excitation(com_amplitude=0.004, band=(0.2, 2.0), components=12, seed=1)
    pert = exc.perturbation(episode=0)
    dt = 1e-3
    t = np.arange(0.0, 200.0, dt)
    r = np.array([pert(tk)[0].copy() for tk in t[::10]])  # 100 Hz
    np.testing.assert_allclose(np.sqrt(np.mean(r**2, axis=0)), 0.004, rtol=0.03)
    spec = np.abs(np.fft.rfft(r[:, 0] * np.hanning(r.shape[0]))) ** 2  # window: no leakage
    f = np.fft.rfftfreq(r.shape[0], 10 * dt)
    inside = (f >= 0.18) & (f <= 2.02)
    assert spec[~inside].sum() < 1e-3 * spec.sum()  # band-limited
    off0, rate = (a.copy() for a in pert(3.0))
    off1 = pert(3.0 + 1e-6)[0].copy()
    np.testing.assert_allclose((off1 - off0) / 1e-6, rate, rtol=1e-4, atol=1e-8)
    other = exc.perturbation(episode=1)
    assert not np.allclose(other(3.0)[0], off0)  # each episode its own phases
    assert Excitation().perturbation() is None and Excitation().steps(0.12) is None


def test_step_schedule_varies_lengths_within_the_spread_every_few_steps():
    sched = Excitation(step_spread=0.02, step_every=2, seed=3).steps(0.12)
    new = [sched.at(k) for k in range(0, 12)]
    assert [x is None for x in new] == [k < 1 or k % 2 == 1 for k in range(12)]
    lengths = [x for x in new if x is not None]
    assert all(0.10 <= x <= 0.14 for x in lengths) and len(set(lengths)) == len(lengths)


@pytest.fixture(scope="module")
def walks():
    """A plain and an excited 6 s collection walk at 0.14 m (about 25 s of wall time)."""
    from sim.collect import CollectConfig, collect_episode
    from sim.profile import load_profile

    prof = load_profile("default")
    exc = Excitation(com_amplitude=0.003, step_spread=0.02, step_every=1, seed=2)
    plain = collect_episode(prof, 0.14, CollectConfig((0.14,), 1.0, 6.0, NO_EXCITATION))
    excited = collect_episode(prof, 0.14, CollectConfig((0.14,), 1.0, 6.0, exc))
    return plain, excited, exc


def test_excited_walk_records_its_offset_moves_the_com_and_varies_steps(walks):
    from sim.collect import ResampleSpec, resample
    from sim.dataset import Dataset

    plain, excited, exc = walks
    a, b = plain.arrays, excited.arrays
    assert "excitation" not in a and b["excitation"].shape == (6000, 2)
    walking = b["walking"] > 0
    off = b["excitation"][walking]
    assert 0.001 < np.sqrt(np.mean(off**2)) < 0.006 and not b["excitation"][~walking].any()
    assert excited.meta.extra["excitation"]["com_amplitude"] == exc.com_amplitude
    # The same walk, moved by the excitation: a few mm of CoM, the same controller.
    d = np.sqrt(np.mean((b["eta"][walking] - a["eta"][walking]) ** 2))
    assert 0.0005 < d < 0.02
    assert excited.meta.extra["controller_model"]["seed"] is None
    assert not excited.meta.extra["metrics"]["fell"]
    # The step lengths vary within the walk (plain: all full steps alike).
    m = excited.meta.extra["metrics"]
    assert abs(m["step_length_mean"] - plain.meta.extra["metrics"]["step_length_mean"]) > 1e-4
    s = resample(Dataset(excited.meta, excited.arrays), ResampleSpec(dt=0.02))
    assert s.w is not None and s.w.shape == (s.n, 4)
    np.testing.assert_allclose(s.w[:, 2:], s.u[:, 0:2] - s.u[:, 2:4], atol=1e-12)
    assert resample(Dataset(plain.meta, plain.arrays), ResampleSpec(dt=0.02)).w is None


def test_every_collection_path_defaults_to_the_chosen_excitation():
    """sim.collect, experiments.gprep and `ddpc collect` collect with DEFAULT_EXCITATION
    (2 mm CoM target, 2 cm step spread; docs/eval/ddpc_tuning.md); 0 switches a part off."""
    import argparse

    from ddpc.cmd_collect import add_arguments, excitation_of
    from experiments.gprep import GJob
    from sim.collect import CollectConfig
    from sim.excitation import DEFAULT_EXCITATION

    assert (DEFAULT_EXCITATION.com_amplitude, DEFAULT_EXCITATION.step_spread) == (0.002, 0.02)
    assert DEFAULT_EXCITATION.active and not NO_EXCITATION.active
    assert CollectConfig().excitation == DEFAULT_EXCITATION
    assert GJob("k", "/nonexistent").excitation == DEFAULT_EXCITATION
    p = argparse.ArgumentParser()
    add_arguments(p)
    assert excitation_of(p.parse_args([])) == DEFAULT_EXCITATION
    off = excitation_of(p.parse_args(["--com-excitation", "0", "--step-spread", "0"]))
    assert not off.active
    assert excitation_of(p.parse_args(["--com-excitation", "0.002"])).step_spread == 0.02
