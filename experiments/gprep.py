"""Stage 1 of the experiments that use DDPC: one G per plant (collected on it, then fitted).

Each job walks the collection episodes on its plant, writes them and the G snapshot into
the experiment's data folder (``<out>/data``, a :class:`store.folder.DataStore`), and returns
the fit summary. Runs then name their G by file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from experiments.parallel import Task
from sim.excitation import DEFAULT_EXCITATION, Excitation
from store.fitting import FitSpec


@dataclass(frozen=True)
class GJob:
    """Which plant to collect on and how to fit."""

    key: str
    """Name of the G (file stem) [-]."""
    data_root: str
    """The experiment's data folder [-]."""
    profile: str = "default"
    """Profile name or path [-]."""
    plant: str = "realistic"
    """The plant collected on ("realistic" or "ideal"): the runs that use this G must walk
    on the same one (a G holds only for the closed loop it was identified on) [-]."""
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
    excitation: Excitation = DEFAULT_EXCITATION
    """Excitation of the collection walks (:data:`sim.excitation.DEFAULT_EXCITATION`, as
    every collection path; :data:`sim.excitation.NO_EXCITATION`: none) [-]."""
    controller_knows_payload: bool = False
    """The collection's controller model has the extra payloads, as the runs' that use this
    G (:attr:`experiments.runs.RunSpec.controller_knows_payload`) [-]."""

    @property
    def g_file(self) -> str:
        """Where the snapshot goes."""
        return str(Path(self.data_root) / "models" / f"{self.key}.npz")


def prepare_g(job: GJob) -> dict:
    """Collects, writes the episodes, fits and writes the snapshot; returns the summary.

    A collection walk that falls is left out and listed in ``collection_fell`` (G is built
    from the walks that did not fall; the fit still checks that their data suffice). The
    collection's low-level controller believes in the runs' nominal model
    (:func:`experiments.runs.controller_model_of`), never the randomized plant's: G describes
    the closed loop it will plan for.

    Raises:
        CollectionFell: Every collection walk fell.
        NotPersistentlyExciting: The walks that did not fall are too few for the fit.
    """
    from core.errors import CollectionFell
    from experiments.runs import (
        RunSpec,
        controller_model_of,
        plant_options_of,
        plant_profile,
        randomization_of,
    )
    from sim.collect import CollectConfig, collect_episode
    from sim.dataset import read_dataset
    from store.folder import DataStore
    from store.pipeline import fit_loaded

    spec = RunSpec("g", profile=job.profile, payloads=job.payloads, model_seed=job.model_seed,
                   controller_knows_payload=job.controller_knows_payload, plant=job.plant)
    store = DataStore(job.data_root)
    cfg = CollectConfig(job.step_lengths, job.step_duration, job.episode_duration,
                        job.excitation)
    profile, randomization = plant_profile(spec), randomization_of(spec)
    nominal = controller_model_of(spec)
    episodes, fell = [], []
    for length in cfg.step_lengths:
        try:
            episodes.append(collect_episode(profile, length, cfg, randomization,
                                            plant_options_of(spec), controller_model=nominal))
        except CollectionFell as exc:  # this plant cannot walk that gait: use the others
            fell.append({"step_length": length, "time": exc.diagnostics.get("time")})
    if not episodes:
        raise CollectionFell("every collection walk fell: no data to build G from",
                             collection_fell=fell)
    paths = store.save_episodes(store.collection_dir(job.key), episodes)
    loaded = [(p, read_dataset(p)) for p in paths]
    report = fit_loaded(loaded, job.fit)
    store.save_snapshot(job.g_file, report, loaded)
    return {"key": job.key, "g_file": job.g_file, **asdict(job), **report.summary(),
            "collection_fell": fell}


def g_tasks(jobs: list[GJob]) -> list[Task]:
    """The stage-1 tasks (named g_<key>)."""
    return [Task(f"g_{j.key}", prepare_g, j) for j in jobs]
