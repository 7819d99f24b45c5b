"""Collection -> samples -> G, from files or in memory (glue shared by the CLI and the runners)."""

from __future__ import annotations

from pathlib import Path

from sim.collect import CollectConfig, Episode, ResampleSpec, Samples, collect, resample
from sim.dataset import Dataset
from sim.model import ExoModel
from sim.plant import PlantOptions
from sim.profile import UserProfile
from sim.randomize import ModelRandomization
from store.fitting import FitReport, FitSpec, fit_episodes


def samples_of(loaded: list[tuple[Path | str, Dataset]], dt: float,
               skip_steps: int = 1) -> list[Samples]:
    """Every episode resampled at ``dt`` (named by its file for error messages)."""
    spec = ResampleSpec(dt=dt, skip_steps=skip_steps)
    return [resample(d, spec, source=Path(p).name) for p, d in loaded]


def fit_loaded(loaded: list[tuple[Path | str, Dataset]], spec: FitSpec,
               skip_steps: int = 1) -> FitReport:
    """Fits G from episodes read back (or made in memory)."""
    return fit_episodes(samples_of(loaded, spec.dt, skip_steps), spec)


def as_loaded(episodes: list[Episode]) -> list[tuple[str, Dataset]]:
    """In-memory episodes in the (name, Dataset) form :func:`fit_loaded` takes."""
    return [(f"memory:L{e.meta.gait['step_length']:.3f}", Dataset(e.meta, e.arrays))
            for e in episodes]


def collect_and_fit(profile: UserProfile, spec: FitSpec, config: CollectConfig | None = None,
                    randomization: ModelRandomization | None = None,
                    plant_options: PlantOptions | None = None,
                    controller_model: ExoModel | None = None) -> FitReport:
    """Collects on the fly (no files) and fits G.

    ``controller_model``: the model of the runs' low-level controller (default: the nominal
    model of ``profile``), never the randomized plant's.
    """
    episodes = collect(profile, config, randomization, plant_options, controller_model)
    return fit_loaded(as_loaded(episodes), spec)
