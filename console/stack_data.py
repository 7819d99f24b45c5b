"""The console's data folder: collection episodes, G snapshots and derived profiles.

Layout under the data folder::

    datasets/<id>.npz      collection episodes (sim.dataset format, kind "collection")
    models/<id>.npz/.json  G snapshots: the matrix, and its hyperparameters and provenance
    profiles/<name>.toml   profiles with a payload added from the console
    sessions/<id>.rrd      session recordings (console.recorder)

Every file is written atomically (temporary file, fsync, rename).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from console.backend import DatasetInfo, ModelReport
from core.errors import ConfigError, DataError
from core.hankel import check_excitation
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from sim.collect import ResampleSpec, Samples, resample
from sim.dataset import read_dataset


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` via a temporary file in the same folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class Candidate:
    """A fitted G with its report (not yet saved or used)."""

    report: ModelReport
    """What the operator sees."""
    model: DataDrivenModel
    """The fitted predictor."""
    hyper: Hyperparameters
    """The hyperparameters it was fitted for."""


def heldout_rmse(model: DataDrivenModel, s: Samples) -> float:
    """RMSE of N-step predictions of eta over every window of ``s`` [m] (NaN if too short)."""
    L = model.t_ini + model.horizon
    errs = []
    for i in range(0, s.n - L + 1):
        ui, yi = s.u[i : i + model.t_ini], s.y[i : i + model.t_ini]
        uf, yf = s.u[i + model.t_ini : i + L], s.y[i + model.t_ini : i + L]
        errs.append(model.predict(ui, yi, uf) - yf)
    return float(np.sqrt(np.mean(np.square(errs)))) if errs else float("nan")


def fit_candidate(
    samples: Sequence[Samples], hyper: Hyperparameters, model_id: str, info: Sequence[DatasetInfo]
) -> Candidate:
    """Fits G on the first T samples of the chosen episodes; scores it on the rest.

    Raises:
        DataError: Too few samples for T plus a held-out window of T_ini + N.
        NotPersistentlyExciting: The inputs lack the rank the fundamental lemma needs.
    """
    u = np.concatenate([s.u for s in samples])
    y = np.concatenate([s.y for s in samples])
    L = hyper.t_ini + hyper.N
    if len(u) < hyper.T + L:
        raise DataError(
            f"the chosen datasets give {len(u)} samples at dt={hyper.dt:g} s; T={hyper.T} plus "
            f"a held-out window of {L} needs {hyper.T + L}: collect longer walks or lower T",
            samples=len(u),
        )
    exc = check_excitation(u[: hyper.T], L, raise_on_failure=False)
    model = DataDrivenModel.fit(u[: hyper.T], y[: hyper.T], hyper.t_ini, hyper.N, hyper.ridge)
    rest = Samples(u=u[hyper.T :], y=y[hyper.T :], t=np.zeros(0), stance=np.zeros(0), dt=hyper.dt)
    report = ModelReport(
        id=model_id,
        datasets=tuple(d.id for d in info),
        rank=exc.rank,
        rank_required=exc.required,
        cond=float(model.cond),
        heldout_rmse=heldout_rmse(model, rest),
        T=hyper.T,
        T_ini=hyper.t_ini,
        N=hyper.N,
        payload_kg=float(info[-1].payload_kg) if info else 0.0,
    )
    return Candidate(report, model, hyper)


class DataStore:
    """Datasets, G snapshots and derived profiles in one data folder."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.datasets_dir = self.root / "datasets"
        self.models_dir = self.root / "models"
        self.profiles_dir = self.root / "profiles"
        for d in (self.datasets_dir, self.models_dir, self.profiles_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._info: dict[str, DatasetInfo] = {}

    # --- datasets ------------------------------------------------------------------------
    def dataset_path(self, dataset_id: str) -> Path:
        """Where dataset ``dataset_id`` lives."""
        return self.datasets_dir / f"{dataset_id}.npz"

    def new_dataset_id(self, step_length: float) -> str:
        """A fresh id, e.g. ``ep003-0.15m``."""
        n = len(list(self.datasets_dir.glob("*.npz"))) + 1
        while True:
            candidate = f"ep{n:03d}-{step_length:.2f}m"
            if not self.dataset_path(candidate).exists():
                return candidate
            n += 1

    def datasets(self) -> list[DatasetInfo]:
        """Collection episodes in the folder, oldest first (metadata read once per file)."""
        out = []
        for path in sorted(self.datasets_dir.glob("*.npz"), key=lambda p: p.stat().st_mtime):
            if path.stem not in self._info:
                data = read_dataset(path)
                if data.meta.kind != "collection":
                    continue
                self._info[path.stem] = DatasetInfo(
                    id=path.stem,
                    step_length=float(data.meta.gait.get("step_length", float("nan"))),
                    samples=data.n_ticks,
                    dt=float(data.meta.dt),
                    profile=data.meta.profile,
                    payload_kg=float(data.meta.payload_mass),
                )
            out.append(self._info[path.stem])
        return out

    def samples(self, ids: Sequence[str], dt: float) -> tuple[list[Samples], list[DatasetInfo]]:
        """The chosen episodes on the dt grid (ConfigError for unknown ids)."""
        known = {d.id: d for d in self.datasets()}
        unknown = [i for i in ids if i not in known]
        if unknown or not ids:
            raise ConfigError(
                f"unknown dataset(s) {unknown}; pick from {sorted(known)}" if unknown
                else "pick at least one dataset to build G from (collect first)"
            )  # fmt: skip
        spec = ResampleSpec(dt=dt)
        out = [resample(read_dataset(self.dataset_path(i)), spec, source=i) for i in ids]
        return out, [known[i] for i in ids]

    # --- G snapshots ---------------------------------------------------------------------
    def new_model_id(self) -> str:
        """A fresh snapshot id, e.g. ``G004``."""
        return f"G{len(list(self.models_dir.glob('*.json'))) + 1:03d}"

    def save_model(self, cand: Candidate) -> None:
        """Writes the snapshot's matrix (.npz) and its provenance (.json)."""
        m, r = cand.model, cand.report
        meta = {
            "report": asdict(r),
            "hyper": {"T": cand.hyper.T, "t_ini": m.t_ini, "N": m.horizon, "dt": cand.hyper.dt,
                      "ridge": m.ridge},
            "method": m.method,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        }  # fmt: skip
        import io

        buf = io.BytesIO()
        np.savez(buf, G=m.G, t_ini=m.t_ini, horizon=m.horizon)
        write_atomic(self.models_dir / f"{r.id}.npz", buf.getvalue())
        write_atomic(self.models_dir / f"{r.id}.json", json.dumps(meta, indent=1).encode())

    def models(self) -> list[ModelReport]:
        """Every saved snapshot's report, oldest first."""
        out = []
        for path in sorted(self.models_dir.glob("*.json")):
            rep = json.loads(path.read_text())["report"]
            rep["datasets"] = tuple(rep["datasets"])
            out.append(ModelReport(**rep))
        return out

    def load_model(self, model_id: str) -> DataDrivenModel:
        """The snapshot's predictor (ConfigError when unknown)."""
        path = self.models_dir / f"{model_id}.npz"
        if not path.is_file():
            raise ConfigError(f"unknown G snapshot {model_id!r}; rebuild G first")
        with np.load(path, allow_pickle=False) as z:
            return DataDrivenModel(
                G=z["G"], t_ini=int(z["t_ini"]), horizon=int(z["horizon"]), m=4, p=6
            )
