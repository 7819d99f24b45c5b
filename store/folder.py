"""The data folder: collection episodes and G snapshots, written atomically.

Layout (root = ``$EXO_DDPC_DATA`` or ``./data``)::

    <root>/collections/<name>/<profile>_L0.120.npz   one episode per step length (1 kHz)
    <root>/models/<name>.npz                          a G snapshot

Both are :mod:`sim.dataset` files (numpy ``.npz`` + JSON metadata, nothing pickled, written
to a temporary file, fsync'ed and renamed). A G snapshot holds the array ``G`` and, in its
metadata (kind ``"g_snapshot"``), the fit hyperparameters, the fit diagnostics (ranks,
conditioning, held-out error) and the provenance of its data: for every episode its path,
SHA-256, profile, payload, model seed and gait.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import DataError
from core.model import DataDrivenModel
from sim.collect import COLLECTION_KIND, Episode
from sim.dataset import Dataset, DatasetMeta, read_dataset, write_dataset
from store.fitting import FitReport, FitSpec

SNAPSHOT_KIND = "g_snapshot"
"""``DatasetMeta.kind`` of a G snapshot."""
ENV_VAR = "EXO_DDPC_DATA"
"""Environment variable naming the data folder."""


def default_root() -> Path:
    """``$EXO_DDPC_DATA`` if set, else ``./data``."""
    return Path(os.environ.get(ENV_VAR) or "data")


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def episode_name(meta: DatasetMeta) -> str:
    """File stem of an episode: profile, model seed and step length."""
    seed = "" if meta.seed is None else f"_seed{meta.seed}"
    return f"{meta.profile}{seed}_L{float(meta.gait.get('step_length', 0.0)):.3f}"


@dataclass(frozen=True)
class Provenance:
    """Where one episode of a G snapshot's data came from."""

    path: str
    """Path of the episode file when the snapshot was made [-]."""
    sha256: str
    """SHA-256 of its bytes [-]."""
    profile: str
    """Profile that walked it [-]."""
    payload: str
    """Its payloads in words [-]."""
    seed: int | None
    """Plant randomization seed (None: nominal model) [-]."""
    gait: dict
    """Gait parameters (step length [m], step duration [s]) [-]."""

    @classmethod
    def of(cls, path: str | Path, data: Dataset) -> Provenance:
        """Provenance of an episode read from ``path``."""
        m = data.meta
        return cls(str(path), sha256(path), m.profile, m.payload, m.seed, dict(m.gait))

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class GSnapshot:
    """A G snapshot read back."""

    model: DataDrivenModel
    """The model G."""
    spec: FitSpec
    """The hyperparameters it was fitted with."""
    diagnostics: dict
    """Fit diagnostics (ranks, conditioning, held-out prediction error)."""
    provenance: tuple[Provenance, ...]
    """The episodes of its data."""
    meta: DatasetMeta
    """The file's metadata (profile, payload, software version, time)."""


class DataStore:
    """The data folder (see the module docstring).

    Args:
        root: The folder (default :func:`default_root`); created on first write.
    """

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_root()

    # ----------------------------------------------------------------- collections
    def collection_dir(self, name: str) -> Path:
        """Folder of a named collection."""
        return self.root / "collections" / name

    def save_episodes(self, folder: str | Path, episodes: list[Episode]) -> list[Path]:
        """Writes each episode atomically into ``folder``; returns the paths."""
        folder = Path(folder)
        return [write_dataset(folder / f"{episode_name(e.meta)}.npz", e.arrays, e.meta)
                for e in episodes]

    def episode_paths(self, items: list[str | Path]) -> list[Path]:
        """Expands files, folders (their ``*.npz``) and collection names into episode files.

        Raises:
            DataError: Something does not exist or a folder holds no episode.
        """
        out: list[Path] = []
        for item in items:
            p = Path(item)
            if not p.exists() and (self.collection_dir(str(item))).is_dir():
                p = self.collection_dir(str(item))
            if p.is_dir():
                files = sorted(p.glob("*.npz"))
                if not files:
                    raise DataError(f"folder {p} holds no .npz episode", path=str(p))
                out.extend(files)
            elif p.is_file():
                out.append(p)
            else:
                raise DataError(f"{item} is neither an episode file, a folder nor a collection "
                                f"in {self.root / 'collections'}", path=str(item))
        return out

    def load_episodes(self, items: list[str | Path]) -> list[tuple[Path, Dataset]]:
        """Reads episodes, checking they are distinct collections of one profile at one tick
        dt, each with finite mu (n, 4) and eta (n, 6).

        Raises:
            DataError: An episode given twice (same file or same bytes), not a collection,
                malformed arrays, mixed tick dt, or mismatched profiles/payloads.
        """
        paths = self.episode_paths(items)
        check_distinct(paths)
        loaded = [(p, read_dataset(p)) for p in paths]
        check_compatible(loaded)
        for p, d in loaded:
            check_episode_arrays(p, d)
        return loaded

    # ----------------------------------------------------------------- G snapshots
    def model_path(self, name: str) -> Path:
        """File of a named G snapshot."""
        return self.root / "models" / f"{name}.npz"

    def save_snapshot(self, path: str | Path, report: FitReport,
                      episodes: list[tuple[Path, Dataset]]) -> Path:
        """Writes G with its hyperparameters, diagnostics and provenance atomically."""
        first = episodes[0][1].meta
        prov = [Provenance.of(p, d).as_dict() for p, d in episodes]
        meta = DatasetMeta(
            profile=first.profile, payload=first.payload, payload_mass=first.payload_mass,
            seed=first.seed, kind=SNAPSHOT_KIND, dt=report.spec.dt,
            extra={"spec": report.spec.as_dict(), "diagnostics": _finite(report.summary()),
                   "provenance": prov, "m": report.model.m, "p": report.model.p},
        )
        return write_dataset(path, {"G": report.model.G}, meta)

    def load_snapshot(self, path: str | Path) -> GSnapshot:
        """Reads a G snapshot.

        Raises:
            DataError: Not a G snapshot, or its metadata lacks the fit facts.
        """
        p = Path(path)
        if not p.exists() and self.model_path(str(path)).is_file():
            p = self.model_path(str(path))
        return read_snapshot(p)


def snapshot_from_bytes(content: bytes) -> GSnapshot:
    """A G snapshot from the bytes of its file (as it travels to a planner process: by
    content, never as a path).

    Raises:
        DataError: Not a G snapshot (see :meth:`DataStore.load_snapshot`).
    """
    import tempfile

    with tempfile.TemporaryDirectory(prefix="exo-ddpc-g-") as d:
        p = Path(d) / "received-G.npz"
        p.write_bytes(content)
        return read_snapshot(p)


def read_snapshot(p: Path) -> GSnapshot:
    """Reads the G snapshot file ``p`` (see :meth:`DataStore.load_snapshot`)."""
    data = read_dataset(p)
    meta = data.meta
    if meta.kind != SNAPSHOT_KIND or "G" not in data.arrays:
        raise DataError(f"{p} is a {meta.kind!r} file, not a G snapshot; make one with "
                        "`ddpc fit`", path=str(p))
    try:
        spec = FitSpec.from_dict(meta.extra["spec"])
        model = DataDrivenModel(G=data.arrays["G"], t_ini=spec.t_ini, horizon=spec.N,
                                m=int(meta.extra["m"]), p=int(meta.extra["p"]),
                                method=str(meta.extra["diagnostics"]["method"]),
                                ridge=spec.ridge, samples=spec.T)
        prov = tuple(Provenance(**d) for d in meta.extra["provenance"])
    except (KeyError, TypeError) as exc:
        raise DataError(f"G snapshot {p} lacks fit metadata ({exc}); refit it",
                        path=str(p)) from exc
    return GSnapshot(model, spec, meta.extra["diagnostics"], prov, meta)


EPISODE_SHAPES = {"t": (), "mu": (4,), "eta": (6,)}
"""Per-tick shape of the arrays a fit reads from a collection episode."""


def check_distinct(paths: list[Path]) -> None:
    """Refuses an episode given twice: the same file, or two files with the same bytes
    (a copy); it would count twice in the Hankel matrices and in the held-out error.

    Raises:
        DataError: Naming both paths.
    """
    seen: dict[str, Path] = {}
    for p in paths:
        for key in (f"path:{p.resolve()}", f"sha:{sha256(p)}"):
            if key in seen:
                raise DataError(f"episode {p} is given twice (also as {seen[key]}); "
                                "pass each episode once", path=str(p), other=str(seen[key]))
            seen[key] = p


def check_episode_arrays(path: Path, data: Dataset) -> None:
    """A collection episode's t, mu and eta: present, (n,), (n, 4), (n, 6) and finite.

    Raises:
        DataError: Naming the file, the array and what is wrong with it.
    """
    for name, shape in EPISODE_SHAPES.items():
        a = data.arrays.get(name)
        if a is None:
            raise DataError(f"episode {path} has no {name!r} array; re-record it with "
                            "`ddpc collect`", path=str(path), array=name)
        if a.shape[1:] != shape or not np.issubdtype(a.dtype, np.number):
            want = f"(n, {shape[0]})" if shape else "(n,)"
            raise DataError(f"episode {path}: {name} has shape {a.shape} ({a.dtype}), "
                            f"expected {want}", path=str(path), array=name, shape=a.shape)
        bad = np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).all(axis=1))
        if bad.size:
            raise DataError(f"episode {path}: {name} is not finite at {bad.size} ticks "
                            f"(first at tick {bad[0]}); re-record it", path=str(path),
                            array=name, ticks=int(bad.size))


def check_compatible(loaded: list[tuple[Path, Dataset]]) -> None:
    """Episodes of one fit: collections, one tick dt, one profile and payload.

    Raises:
        DataError: Naming the offending files and what differs.
    """
    if not loaded:
        raise DataError("no episodes given; record some with `ddpc collect`")
    for p, d in loaded:
        if d.meta.kind != COLLECTION_KIND:
            raise DataError(f"{p} is a {d.meta.kind!r} recording, not a collection episode",
                            path=str(p))
    _same(loaded, lambda m: round(m.dt, 9), "tick dt [s]", "record all at one dt")
    _same(loaded, lambda m: (m.profile, m.payload, round(m.payload_mass, 6)),
          "profile/payload", "fit one G per profile (with or without its payload)")


def _same(loaded: list[tuple[Path, Dataset]], key: Any, what: str, advice: str) -> None:
    groups: dict[Any, list[str]] = {}
    for p, d in loaded:
        groups.setdefault(key(d.meta), []).append(p.name)
    if len(groups) > 1:
        detail = "; ".join(f"{k}: {', '.join(v)}" for k, v in groups.items())
        raise DataError(f"episodes have mixed {what} ({detail}); {advice}",
                        groups={str(k): v for k, v in groups.items()})


def _finite(obj: Any) -> Any:
    """Replaces non-finite floats by None so the metadata is strict JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return None
    return float(obj) if isinstance(obj, np.floating) else obj
