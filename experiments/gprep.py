"""Stage 1 of the experiments that use DDPC: one G per plant (collected on it, then fitted).

Each job walks the collection episodes on its plant, writes them and the G snapshot into
the experiment's data folder (``<out>/data``, a :class:`ddpc.store.DataStore`), and returns
the fit summary. Runs then name their G by file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from experiments.fitting import FitSpec
from experiments.parallel import Task


@dataclass(frozen=True)
class GJob:
    """Which plant to collect on and how to fit."""

    key: str
    """Name of the G (file stem) [-]."""
    data_root: str
    """The experiment's data folder [-]."""
    profile: str = "default"
    """Profile name or path [-]."""
    payloads: tuple[str, ...] = ()
    """Extra payloads on the plant during collection [-]."""
    model_seed: int | None = None
    """Randomized plant [-]."""
    step_lengths: tuple[float, ...] = (0.10, 0.12, 0.15)
    """Collection step lengths (paper: 0.10-0.15 m) [m]."""
    step_duration: float = 1.0
    """Step duration of the collection walks [s]."""
    episode_duration: float = 10.0
    """Length of each collection walk [s] (about 375 samples at 0.02 s after the start)."""
    fit: FitSpec = field(default_factory=FitSpec)
    """Hyperparameters of the fit."""

    @property
    def g_file(self) -> str:
        """Where the snapshot goes."""
        return str(Path(self.data_root) / "models" / f"{self.key}.npz")


def prepare_g(job: GJob) -> dict:
    """Collects, writes the episodes, fits and writes the snapshot; returns the summary."""
    from ddpc.store import DataStore
    from experiments.pipeline import fit_loaded
    from experiments.runs import RunSpec, plant_profile, randomization_of
    from sim.collect import CollectConfig, collect
    from sim.dataset import read_dataset

    spec = RunSpec("g", profile=job.profile, payloads=job.payloads, model_seed=job.model_seed)
    store = DataStore(job.data_root)
    episodes = collect(plant_profile(spec),
                       CollectConfig(job.step_lengths, job.step_duration, job.episode_duration),
                       randomization_of(spec))
    paths = store.save_episodes(store.collection_dir(job.key), episodes)
    loaded = [(p, read_dataset(p)) for p in paths]
    report = fit_loaded(loaded, job.fit)
    store.save_snapshot(job.g_file, report, loaded)
    return {"key": job.key, "g_file": job.g_file, **asdict(job), **report.summary()}


def g_tasks(jobs: list[GJob]) -> list[Task]:
    """The stage-1 tasks (named g_<key>)."""
    return [Task(f"g_{j.key}", prepare_g, j) for j in jobs]
