"""Collection walks, resampling, the data folder and the collect -> fit round trip from files."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import ConfigError, DataError
from sim.collect import (
    CollectConfig,
    ResampleSpec,
    collect,
    parse_payload,
    resample,
    with_payloads,
)
from sim.dataset import Dataset, read_dataset, write_dataset
from sim.profile import load_profile
from store.fitting import FitSpec
from store.folder import DataStore, check_compatible
from store.pipeline import fit_loaded


@pytest.fixture(scope="module")
def episodes():
    # Two short walks (about 5 s of wall time in all on this machine).
    return collect(load_profile("default"), CollectConfig((0.10, 0.14), 1.0, 7.0))


def test_episode_records_mu_eta_in_both_foot_frames(episodes):
    ep = episodes[1]
    a = ep.arrays
    assert a["mu"].shape == (7000, 4) and a["eta"].shape == (7000, 6)
    assert ep.meta.kind == "collection" and ep.meta.dt == 0.001
    assert ep.meta.gait["step_length"] == 0.14 and ep.meta.profile == "default"
    assert not ep.meta.extra["metrics"]["fell"]
    # eta_L - eta_R is p_R - p_L: the same for CoM and CoP (mu_L - mu_R), tick by tick.
    np.testing.assert_allclose(a["eta"][:, 0:2] - a["eta"][:, 3:5],
                               a["mu"][:, 0:2] - a["mu"][:, 2:4], atol=1e-9)
    # The CoM is about 0.8 m above both soles while walking.
    walking = a["walking"] > 0
    assert np.all(np.abs(a["eta"][walking][:, [2, 5]] - 0.8) < 0.1)
    assert a["step_index"].max() >= 5


def test_resample_takes_every_kth_walking_tick(episodes):
    d = Dataset(episodes[0].meta, episodes[0].arrays)
    s = resample(d, ResampleSpec(dt=0.02, skip_steps=1, cop_average=False))
    a = d.arrays
    first = np.flatnonzero((a["step_index"] >= 1) & (a["walking"] > 0))[0]
    np.testing.assert_array_equal(s.u[0], a["mu"][first])
    np.testing.assert_array_equal(s.y[3], a["eta"][first + 60])
    avg = resample(d, ResampleSpec(dt=0.02, skip_steps=1))  # CoP: mean of the last 20 ticks
    np.testing.assert_allclose(avg.u[3], a["mu"][first + 41:first + 61].mean(axis=0),
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(avg.y, s.y)
    np.testing.assert_allclose(np.diff(s.t), 0.02, atol=1e-9)
    assert s.n == len(range(first, np.flatnonzero(a["walking"] > 0)[-1] + 1, 20))
    with pytest.raises(DataError, match="not a whole multiple"):
        resample(d, ResampleSpec(dt=0.0155))


def test_collect_fit_round_trip_from_files(episodes, tmp_path):
    store = DataStore(tmp_path)
    paths = store.save_episodes(store.collection_dir("default"), episodes)
    assert [p.name for p in paths] == ["default_L0.100.npz", "default_L0.140.npz"]
    loaded = store.load_episodes(["default"])
    spec = FitSpec(T=300, t_ini=10, N=20, dt=0.02)
    report = fit_loaded(loaded, spec)
    assert report.input_rank == report.input_rows == 120
    assert report.holdout is not None and report.holdout.rms_xy < 0.01
    out = store.save_snapshot(store.model_path("g"), report, loaded)
    snap = store.load_snapshot("g")
    assert out == tmp_path / "models" / "g.npz"
    np.testing.assert_array_equal(snap.model.G, report.model.G)
    assert snap.spec == spec and snap.model.t_ini == 10 and snap.model.horizon == 20
    assert [p.gait["step_length"] for p in snap.provenance] == [0.10, 0.14]
    import hashlib
    assert snap.provenance[0].sha256 == hashlib.sha256(paths[0].read_bytes()).hexdigest()
    assert snap.diagnostics["holdout"]["windows"] == report.holdout.windows
    # From memory and from files: the same G.
    pairs = zip(paths, episodes, strict=True)
    again = fit_loaded([(p, Dataset(e.meta, e.arrays)) for p, e in pairs], spec)
    np.testing.assert_array_equal(again.model.G, report.model.G)


def test_store_rejects_mixed_dt_and_profiles(episodes, tmp_path):
    from dataclasses import replace
    e0, e1 = episodes
    a = write_dataset(tmp_path / "a.npz", e0.arrays, e0.meta)
    b = write_dataset(tmp_path / "b.npz", e1.arrays, replace(e1.meta, dt=0.002))
    c = write_dataset(tmp_path / "c.npz", e1.arrays, replace(e1.meta, profile="user163_52kg"))
    load = [(p, read_dataset(p)) for p in (a, b)]
    with pytest.raises(DataError, match="mixed tick dt"):
        check_compatible(load)
    with pytest.raises(DataError, match="mixed profile/payload") as err:
        check_compatible([(p, read_dataset(p)) for p in (a, c)])
    assert "c.npz" in str(err.value)
    run = write_dataset(tmp_path / "r.npz", e0.arrays, replace(e0.meta, kind="run"))
    with pytest.raises(DataError, match="not a collection"):
        check_compatible([(run, read_dataset(run))])
    with pytest.raises(DataError, match="not a G snapshot"):
        DataStore(tmp_path).load_snapshot(a)
    with pytest.raises(DataError, match="neither an episode"):
        DataStore(tmp_path).episode_paths(["nothing"])


def test_payload_parsing_and_config_errors():
    p = parse_payload("load20:20:pelvis:0.05,0,0.10")
    assert (p.name, p.mass, p.body, p.offset) == ("load20", 20.0, "pelvis", (0.05, 0.0, 0.10))
    prof = with_payloads(load_profile("default"), (p,))
    assert prof.payload_mass == 20.0
    for bad in ("x:20", "x:abc:pelvis", "x:20:head", "x:80:pelvis"):
        with pytest.raises(ConfigError):
            parse_payload(bad)
    with pytest.raises(ConfigError, match="outside"):
        CollectConfig((0.5,))
    with pytest.raises(ConfigError, match="too short"):
        CollectConfig((0.1,), 1.0, 2.0)


def test_collection_on_a_randomized_plant_runs_the_nominal_controller(monkeypatch):
    """The collection's controller believes in the nominal model (as every DDPC run's), not
    the randomized plant's; ``ddpc walk --collect`` and the on-the-fly G go through here."""
    import sim.collect
    from sim.randomize import ModelRandomization
    from store.pipeline import collect_and_fit

    exos = []

    class Stop(Exception):
        pass

    def walk_session(exo, *args, **kwargs):
        exos.append(exo)
        raise Stop

    monkeypatch.setattr(sim.collect, "walk_session", walk_session)
    prof = load_profile("default")
    with pytest.raises(Stop):
        sim.collect.collect_episode(prof, 0.12, randomization=ModelRandomization(3))
    with pytest.raises(Stop):
        collect_and_fit(prof, FitSpec(), randomization=ModelRandomization(3))
    for exo in exos:
        assert exo.model.randomization is not None and exo.model.randomization.seed == 3
        assert exo.controller_model.randomization is None
        assert exo.controller_model.profile == prof
