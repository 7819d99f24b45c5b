"""experiments.gprep.prepare_g: a collection walk that falls is left out, not fatal."""

import pytest

import sim.collect
from core.errors import CollectionFell
from experiments.gprep import GJob, prepare_g
from store.fitting import FitSpec

real_collect = sim.collect.collect_episode


def _falls_at(lengths):
    def collect_episode(profile, length, config, *args, **kwargs):
        if length in lengths:
            raise CollectionFell("the collection walk fell", step_length=length, time=1.25)
        return real_collect(profile, length, config, *args, **kwargs)
    return collect_episode


def test_fallen_walk_left_out_and_listed(tmp_path, monkeypatch):
    monkeypatch.setattr(sim.collect, "collect_episode", _falls_at({0.10}))
    job = GJob("m", str(tmp_path), step_lengths=(0.10, 0.12), episode_duration=8.0,
               fit=FitSpec(T=150, t_ini=4, N=6))
    out = prepare_g(job)
    assert out["collection_fell"] == [{"step_length": 0.10, "time": 1.25}]
    assert (tmp_path / "models" / "m.npz").is_file()
    episodes = sorted(p.name for p in (tmp_path / "collections" / "m").glob("*.npz"))
    assert episodes == ["default_L0.120.npz"]


def test_every_walk_fell_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(sim.collect, "collect_episode", _falls_at({0.10, 0.12}))
    job = GJob("m", str(tmp_path), step_lengths=(0.10, 0.12), episode_duration=8.0,
               fit=FitSpec(T=150, t_ini=4, N=6))
    with pytest.raises(CollectionFell, match="every collection walk fell") as info:
        prepare_g(job)
    assert [f["step_length"] for f in info.value.diagnostics["collection_fell"]] == [0.10, 0.12]
    assert not (tmp_path / "models" / "m.npz").exists()


def test_collection_controller_is_the_runs_nominal_model(tmp_path, monkeypatch):
    """G must be identified on the loop it plans for: the collection's low-level controller
    believes in the same nominal model as the DDPC runs' (never the randomized plant's)."""
    from experiments.runs import RunSpec, build_exo

    seen = []

    def collect_episode(profile, length, config, randomization=None, plant_options=None,
                        controller_model=None):
        seen.append((randomization, controller_model))
        raise CollectionFell("stop here", step_length=length, time=0.0)

    monkeypatch.setattr(sim.collect, "collect_episode", collect_episode)
    job = GJob("m", str(tmp_path), model_seed=7, step_lengths=(0.10,), episode_duration=8.0)
    with pytest.raises(CollectionFell):
        prepare_g(job)
    ((rand, ctl_model),) = seen
    assert rand is not None and rand.seed == 7  # the plant is the randomized model
    run = build_exo(RunSpec("r", controller="ddpc", model_seed=7))
    assert ctl_model is not None and ctl_model.randomization is None
    assert run.controller_model.randomization is None
    assert ctl_model.profile == run.controller_model.profile
    assert ctl_model.total_mass == run.controller_model.total_mass
    for a, b in zip(ctl_model.links, run.controller_model.links, strict=True):
        ia, ib = a.inertial, b.inertial  # every mass, CoM and inertia
        assert ia.mass == ib.mass and (ia.com == ib.com).all() and (ia.inertia == ib.inertia).all()


def test_collection_walks_carry_the_jobs_excitation(tmp_path, monkeypatch):
    """prepare_g hands GJob.excitation (default: the collections' chosen excitation) to
    every collection walk."""
    from sim.excitation import DEFAULT_EXCITATION, NO_EXCITATION

    seen = []

    def collect_episode(profile, length, config, *args, **kwargs):
        seen.append(config.excitation)
        raise CollectionFell("stop here", step_length=length, time=0.0)

    monkeypatch.setattr(sim.collect, "collect_episode", collect_episode)
    for job in (GJob("a", str(tmp_path), step_lengths=(0.10, 0.12), episode_duration=8.0),
                GJob("b", str(tmp_path), step_lengths=(0.10,), episode_duration=8.0,
                     excitation=NO_EXCITATION)):
        with pytest.raises(CollectionFell):
            prepare_g(job)
    assert seen == [DEFAULT_EXCITATION, DEFAULT_EXCITATION, NO_EXCITATION]
