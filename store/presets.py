"""Per-user presets: profile, payload, controller, hyperparameters and the accepted G, saved as
one versioned TOML file that names its G file by content hash.

A preset is what a clinician loads at the start of a user's next session. Each save writes a
new *revision* (the one before is kept under ``revisions/``); the G snapshot is copied once
into ``presets/g/<sha256>.npz`` (content-addressed, never overwritten), so a preset keeps
working when ``models/`` is cleaned up, and a changed G file is refused, not silently used.
:func:`diff` lists what loading a preset would change, for the operator to see first.
"""

from __future__ import annotations

import hashlib
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from core.errors import ConfigError, DataError
from sim.atomic import write_bytes_atomic
from store.names import check_name

FORMAT = 1
"""Version of the preset file layout."""

HyperValue = float | int | str | tuple[float, ...]
"""One hyperparameter as the console names it (flat: ``T``, ``Q``...)."""


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class PresetState:
    """What a preset sets (and what the console runs now, to compare with)."""

    profile: str
    """User profile name."""
    payload_kg: float
    """Payload on top of the profile [kg]."""
    controller: str
    """nominal, lip or ddpc."""
    hyper: dict[str, HyperValue] = field(default_factory=dict)
    """Planner hyperparameters by their console names (T, T_ini, N, dt, Q, R, ...)."""
    g_sha256: str = ""
    """SHA-256 of the accepted G snapshot file (empty: none)."""
    g_source: str = ""
    """The snapshot id it was accepted as (shown to the operator; informational)."""


@dataclass(frozen=True)
class Preset:
    """One saved revision of a user's preset."""

    name: str
    """The user (file name of the preset)."""
    revision: int
    """1 for the first save, then one more per save [-]."""
    saved: str
    """When it was saved (ISO 8601 with the UTC offset)."""
    state: PresetState
    """What it sets."""
    g_path: Path | None = None
    """The content-addressed G file (None without a G)."""


@dataclass(frozen=True)
class Change:
    """One field a preset would change."""

    field: str
    """What (profile, payload [kg], controller, G, or a hyperparameter name)."""
    current: str
    """Its value now."""
    preset: str
    """The preset's value."""


def _text(v: Any) -> str:
    if isinstance(v, tuple | list):
        return ", ".join(f"{x:g}" for x in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def _g_text(s: PresetState) -> str:
    return f"{s.g_source or '?'} ({s.g_sha256[:12]})" if s.g_sha256 else "none"


def diff(current: PresetState, preset: PresetState) -> list[Change]:
    """What loading ``preset`` over ``current`` would change, in the order it is applied."""
    out = []
    if current.profile != preset.profile:
        out.append(Change("profile", current.profile, preset.profile))
    if abs(current.payload_kg - preset.payload_kg) > 1e-9:
        out.append(Change("payload [kg]", _text(current.payload_kg), _text(preset.payload_kg)))
    for k in sorted(set(current.hyper) | set(preset.hyper)):
        a, b = current.hyper.get(k), preset.hyper.get(k)
        if b is not None and _text(a) != _text(b):
            out.append(Change(k, "-" if a is None else _text(a), _text(b)))
    if current.g_sha256 != preset.g_sha256:
        out.append(Change("G", _g_text(current), _g_text(preset)))
    if current.controller != preset.controller:
        out.append(Change("controller", current.controller, preset.controller))
    return out


class PresetStore:
    """``<data>/presets``: presets by user name, their revisions and their G files."""

    def __init__(self, data_root: str | Path) -> None:
        self.dir = Path(data_root) / "presets"

    def path(self, name: str) -> Path:
        """The current revision's file."""
        return self.dir / f"{check_name(name, 'preset')}.toml"

    def names(self) -> list[str]:
        """Users with a preset, sorted."""
        return sorted(p.stem for p in self.dir.glob("*.toml"))

    def g_path(self, digest: str) -> Path:
        """Where the G file of hash ``digest`` is kept."""
        return self.dir / "g" / f"{digest}.npz"

    def save(self, name: str, state: PresetState, g_file: Path | None = None) -> Preset:
        """Saves a new revision; ``g_file``: the accepted G snapshot (copied by content hash).

        Raises:
            ConfigError: A bad name, or a G hash given without its file.
        """
        path = self.path(name)
        if g_file is not None:
            digest = sha256(g_file)
            dest = self.g_path(digest)
            if not dest.is_file():
                write_bytes_atomic(dest, Path(g_file).read_bytes())
            state = PresetState(**{**asdict(state), "g_sha256": digest})
        elif state.g_sha256:
            raise ConfigError("a preset naming a G needs its file; pass the snapshot")
        rev = 1
        if path.is_file():
            old = self.load(name)
            rev = old.revision + 1
            keep = self.dir / "revisions" / f"{name}.r{old.revision:04d}.toml"
            write_bytes_atomic(keep, path.read_bytes())
        saved = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        write_bytes_atomic(path, tomli_w.dumps(_to_toml(name, rev, saved, state)).encode())
        return Preset(name, rev, saved, state, self.g_path(state.g_sha256) if state.g_sha256
                      else None)  # fmt: skip

    def load(self, name: str) -> Preset:
        """The current revision of ``name``'s preset.

        Raises:
            DataError: Missing preset, unknown format, missing fields, or a G file that is
                missing or whose bytes no longer match the hash the preset names.
        """
        path = self.path(name)
        if not path.is_file():
            have = ", ".join(self.names()) or "none yet"
            raise DataError(f"no preset {name!r} in {self.dir} (presets: {have}); save one "
                            "from the Session tab first", path=str(path))  # fmt: skip
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise DataError(f"preset {path} is not valid TOML: {exc}", path=str(path)) from exc
        preset = _from_toml(doc, path)
        if preset.state.g_sha256:
            g = self.g_path(preset.state.g_sha256)
            if not g.is_file():
                raise DataError(f"preset {name!r} names G {preset.state.g_sha256[:12]}, but "
                                f"{g} is missing; save the preset again", path=str(g))  # fmt: skip
            if sha256(g) != preset.state.g_sha256:
                raise DataError(f"G file {g} was changed after preset {name!r} named it (hash "
                                "mismatch); it is not used", path=str(g))  # fmt: skip
            preset = Preset(preset.name, preset.revision, preset.saved, preset.state, g)
        return preset


def _to_toml(name: str, rev: int, saved: str, s: PresetState) -> dict:
    hyper = {k: list(v) if isinstance(v, tuple) else v for k, v in s.hyper.items()}
    planner: dict[str, Any] = {"controller": s.controller, "hyper": hyper}
    if s.g_sha256:
        planner["g"] = {"sha256": s.g_sha256, "file": f"g/{s.g_sha256}.npz",
                        "source": s.g_source}  # fmt: skip
    return {"format": FORMAT, "name": name, "revision": rev, "saved": saved,
            "device": {"profile": s.profile, "payload_kg": float(s.payload_kg)},
            "planner": planner}  # fmt: skip


def _from_toml(doc: dict, path: Path) -> Preset:
    fmt = doc.get("format")
    if fmt != FORMAT:
        raise DataError(f"preset {path} has format {fmt!r}; this console reads format {FORMAT} "
                        "(written by another version?)", path=str(path))  # fmt: skip
    try:
        dev, pl = doc["device"], doc["planner"]
        g = pl.get("g", {})
        hyper = {k: tuple(v) if isinstance(v, list) else v for k, v in pl["hyper"].items()}
        state = PresetState(
            profile=str(dev["profile"]), payload_kg=float(dev["payload_kg"]),
            controller=str(pl["controller"]), hyper=hyper,
            g_sha256=str(g.get("sha256", "")), g_source=str(g.get("source", "")),
        )  # fmt: skip
        return Preset(str(doc["name"]), int(doc["revision"]), str(doc["saved"]), state)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"preset {path} lacks or mistypes a field ({exc}); save it again",
                        path=str(path)) from exc  # fmt: skip
