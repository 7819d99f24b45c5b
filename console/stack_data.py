"""The console's view of the data folder (``store.folder``): episodes, G snapshots, profiles.

The layout is the one ``ddpc collect`` / ``ddpc fit`` use, so files made from the page and
from the command line mix::

    collections/<collection>/<episode>.npz  collection episodes (one folder per button press)
    models/<id>.npz                         G snapshots with hyperparameters and provenance
    profiles/<name>.toml                    profiles with a payload added from the console
    sessions/<id>.rrd                       session recordings (console.recorder)

G is fitted by ``store.fitting`` (mosaic Hankel over the episodes, held-out error).
Every file is written atomically.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from console.backend import DatasetInfo, ModelReport
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from sim.atomic import write_bytes_atomic
from sim.collect import COLLECTION_KIND
from sim.dataset import read_dataset
from store.fitting import FitReport, FitSpec
from store.folder import DataStore as FolderStore
from store.pipeline import fit_loaded


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically (:func:`sim.atomic.write_bytes_atomic`)."""
    write_bytes_atomic(path, data)


def report_of(
    model_id: str, fit: FitReport, datasets: Sequence[str], payload: float
) -> ModelReport:
    """The operator's view of a fit: excitation rank, conditioning, held-out error."""
    return ModelReport(
        id=model_id,
        datasets=tuple(datasets),
        rank=fit.input_rank,
        rank_required=fit.input_rows,
        cond=float(fit.cond),
        heldout_rmse=float(fit.holdout.rms) if fit.holdout is not None else float("nan"),
        T=fit.spec.T,
        T_ini=fit.spec.t_ini,
        N=fit.spec.N,
        payload_kg=payload,
        dt=fit.spec.dt,
        predictor=fit.spec.predictor,
        noncausality=float(fit.noncausality),
    )


def fit_spec(h: Hyperparameters, predictor: str = "pinv") -> FitSpec:
    """The fit hyperparameters inside a planner hyperparameter set, with a predictor."""
    return FitSpec.of(h, predictor)


class DataStore:
    """Episodes (by id ``<collection>/<episode>``), G snapshots and derived profiles."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.folder = FolderStore(self.root)
        self.profiles_dir = self.root / "profiles"
        for d in (self.root / "collections", self.root / "models", self.profiles_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._info: dict[str, DatasetInfo] = {}
        self._reports: dict[str, ModelReport] = {}

    # --- datasets ------------------------------------------------------------------------
    def new_collection(self) -> str:
        """A fresh collection folder name, e.g. ``console-20261213-041500``."""
        base = time.strftime("console-%Y%m%d-%H%M%S")
        name, n = base, 1
        while self.folder.collection_dir(name).exists():
            n += 1
            name = f"{base}-{n}"
        return name

    def episode_path(self, collection: str, index: int, step_length: float) -> Path:
        """Where the ``index``-th episode of a console collection goes."""
        return self.folder.collection_dir(collection) / f"{index:02d}_L{step_length:.3f}.npz"

    def dataset_path(self, dataset_id: str) -> Path:
        """File of dataset ``<collection>/<episode>``."""
        return self.root / "collections" / f"{dataset_id}.npz"

    def datasets(self) -> list[DatasetInfo]:
        """Collection episodes in the folder, oldest first (metadata read once per file)."""
        out = []
        files = (self.root / "collections").glob("*/*.npz")
        for path in sorted(files, key=lambda p: (p.stat().st_mtime, p.name)):
            ds_id = f"{path.parent.name}/{path.stem}"
            if ds_id not in self._info:
                data = read_dataset(path)
                if data.meta.kind != COLLECTION_KIND:
                    continue
                self._info[ds_id] = DatasetInfo(
                    id=ds_id,
                    step_length=float(data.meta.gait.get("step_length", float("nan"))),
                    samples=data.n_ticks,
                    dt=float(data.meta.dt),
                    profile=data.meta.profile,
                    payload_kg=float(data.meta.payload_mass),
                )
            out.append(self._info[ds_id])
        return out

    def fit(self, ids: Sequence[str], hyper: Hyperparameters, predictor: str = "pinv"
            ) -> ModelReport:
        """Fits G from the chosen episodes and saves it as a new snapshot.

        Raises:
            ConfigError: No or unknown datasets.
            DataError: Mixed profiles/payloads, too few samples for T.
            NotPersistentlyExciting: The CoP data lack the rank the fundamental lemma needs.
        """
        known = {d.id: d for d in self.datasets()}
        unknown = [i for i in ids if i not in known]
        if unknown or not ids:
            raise ConfigError(
                f"unknown dataset(s) {unknown}; pick from {sorted(known)}" if unknown
                else "pick at least one dataset to build G from (collect first)"
            )  # fmt: skip
        loaded = self.folder.load_episodes([self.dataset_path(i) for i in ids])
        fit = fit_loaded(loaded, fit_spec(hyper, predictor))
        model_id = self.new_model_id()
        report = report_of(model_id, fit, ids, known[ids[-1]].payload_kg)
        self.folder.save_snapshot(self.folder.model_path(model_id), fit, loaded)
        self._reports[model_id] = report
        return report

    # --- G snapshots ---------------------------------------------------------------------
    def new_model_id(self) -> str:
        """A fresh snapshot id, e.g. ``G004``."""
        n = len(list((self.root / "models").glob("*.npz"))) + 1
        while self.folder.model_path(f"G{n:03d}").exists():
            n += 1
        return f"G{n:03d}"

    def models(self) -> list[ModelReport]:
        """Every snapshot in the folder (``ddpc fit`` ones too), oldest first."""
        out = []
        files = sorted((self.root / "models").glob("*.npz"), key=lambda p: p.stat().st_mtime)
        for path in files:
            if path.stem not in self._reports:
                snap = self.folder.load_snapshot(path)
                d, spec = snap.diagnostics, snap.spec
                hold = d.get("holdout") or {}
                self._reports[path.stem] = ModelReport(
                    id=path.stem,
                    datasets=tuple(Path(p.path).parent.name + "/" + Path(p.path).stem
                                   for p in snap.provenance),
                    rank=int(d["input_rank"]), rank_required=int(d["input_rows"]),
                    cond=float(d["cond"] if d["cond"] is not None else np.inf),
                    heldout_rmse=float(hold.get("rms", np.nan) or np.nan),
                    T=spec.T, T_ini=spec.t_ini, N=spec.N, payload_kg=snap.meta.payload_mass,
                    dt=spec.dt,
                    predictor=spec.predictor,
                    noncausality=float(np.nan if d.get("noncausality") is None
                                       else d["noncausality"]),
                )  # fmt: skip
            out.append(self._reports[path.stem])
        return out

    def load_model(self, model_id: str) -> DataDrivenModel:
        """The snapshot's predictor (ConfigError when unknown)."""
        path = self.folder.model_path(model_id)
        if not path.is_file():
            raise ConfigError(f"unknown G snapshot {model_id!r}; rebuild G first")
        return self.folder.load_snapshot(path).model

    # --- presets -------------------------------------------------------------------------
    def snapshot_file(self, model_id: str) -> Path | None:
        """The file of G snapshot ``model_id`` (None when unknown)."""
        path = self.folder.model_path(model_id)
        return path if path.is_file() else None

    def import_snapshot(self, path: Path) -> str:
        """Makes a G snapshot file (a preset's) one of the folder's: the id of the snapshot
        with the same bytes if there is one, else a copy under a new id.

        Raises:
            DataError: The file is not a G snapshot.
        """
        from store.presets import sha256

        digest = sha256(path)
        for f in sorted((self.root / "models").glob("*.npz")):
            if sha256(f) == digest:
                return f.stem
        self.folder.load_snapshot(path)  # refuses anything that is not a G snapshot
        model_id = self.new_model_id()
        write_atomic(self.folder.model_path(model_id), Path(path).read_bytes())
        return model_id
