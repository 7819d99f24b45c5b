"""User profiles: who is inside the exoskeleton, the device link lengths and the payloads.

A profile is a small TOML file a clinician can read and edit::

    name = "default"
    description = "1.75 m / 75 kg user, Winter link lengths"
    height = 1.75          # [m]
    mass = 75.0            # [kg], 0 = empty device (no user inside)
    # thigh_length = 0.429 # [m] device thigh link; default 0.245 * height (Winter)
    # shank_length = 0.431 # [m] device shank link; default 0.246 * height (Winter)

    [[payloads]]
    name = "backpack"
    mass = 20.0            # [kg]
    body = "pelvis"        # pelvis, torso, thigh_l, shank_l, foot_l, ... (see PAYLOAD_BODIES)
    offset = [-0.15, 0.0, 0.10]  # [m] in that body's frame
    radius = 0.10          # [m] treated as a solid sphere

Shipped profiles live in ``sim/profiles/*.toml``; :func:`load_profile` takes one of their
names or a path to any TOML file.

The device's user range: height 1.50-1.90 m and mass 40-90 kg (the range Atalante-class
exoskeletons are prescribed for, e.g. Wandercraft's indications for Atalante), and the
adjustable link lengths that range needs (Winter's fractions of those heights, +-1 cm). A
profile outside it is refused with a :class:`ProfileError` naming the limit: the gait
generator, the joint limits and the controller are only checked inside it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.errors import ConfigError
from sim import anthropometry as anth

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"

PAYLOAD_BODIES = (
    "pelvis",
    "torso",
    *(f"{b}_{s}" for s in ("l", "r") for b in ("thigh", "shank", "foot")),
)
"""Bodies a payload may be attached to."""

HEIGHT_RANGE = (1.50, 1.90)
"""The device's user heights [m] (also for an empty device: the height sets its lengths)."""
MASS_RANGE = (40.0, 90.0)
"""The device's user masses [kg] (0 is also accepted: the device without a user)."""
THIGH_RANGE = (0.36, 0.47)
"""Adjustable device thigh link length [m]: 0.245 x 1.50-1.90 m, +-1 cm."""
SHANK_RANGE = (0.36, 0.47)
"""Adjustable device shank link length [m]: 0.246 x 1.50-1.90 m, +-1 cm."""
PAYLOAD_MASS_RANGE = (0.0, 60.0)
"""Accepted payload masses [kg]."""
PAYLOAD_OFFSET_MAX = 0.5
"""Largest payload offset from its body origin, per axis [m]."""


class ProfileError(ConfigError):
    """A user profile is malformed or physically impossible (the message names the field)."""


@dataclass(frozen=True)
class Payload:
    """A point-like load rigidly attached to one body of the device."""

    name: str
    """Label shown to the operator, e.g. "vest" [-]."""
    mass: float
    """Mass [kg]."""
    body: str
    """Body it rides on, one of :data:`PAYLOAD_BODIES` [-]."""
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position of its centre of mass in that body's frame [m]."""
    radius: float = 0.10
    """Radius of the solid sphere used for its inertia [m]."""


@dataclass(frozen=True)
class UserProfile:
    """A user of the exoskeleton and the device settings for that user."""

    name: str
    """Profile name [-]."""
    height: float
    """User body height [m]; sizes the user's segments (Winter)."""
    mass: float
    """User body mass [kg]; 0 means the device runs empty (no user inside)."""
    thigh_length: float
    """Device thigh link length, hip to knee axis [m]."""
    shank_length: float
    """Device shank link length, knee to ankle axis [m]."""
    payloads: tuple[Payload, ...] = field(default_factory=tuple)
    """Loads carried by the device or the user [-]."""
    description: str = ""
    """Free text for the operator [-]."""

    @property
    def payload_mass(self) -> float:
        """Sum of the payload masses [kg]."""
        return float(sum(p.mass for p in self.payloads))

    @property
    def has_user(self) -> bool:
        """Whether a user is inside the device."""
        return self.mass > 0.0


def _number(where: str, d: dict[str, Any], key: str, default: float | None = None) -> float:
    if key not in d:
        if default is None:
            raise ProfileError(f"{where}: field '{key}' is missing; add '{key} = <number>'")
        return default
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProfileError(f"{where}: field '{key}' must be a number, got {value!r}", field=key)
    if not math.isfinite(value):
        raise ProfileError(f"{where}: field '{key}' must be finite, got {value!r}", field=key)
    return float(value)


def _check_range(where: str, key: str, value: float, lo: float, hi: float, unit: str,
                 what: str = "") -> None:
    if not lo <= value <= hi:
        raise ProfileError(
            f"{where}: {key} {value:g} {unit} is outside {what}{lo:g}-{hi:g} {unit}",
            field=key,
            value=value,
            limits=(lo, hi),
        )


_USER_RANGE = "the device's user range "
_ADJUST_RANGE = "the device's adjustable range "


def _payload_from_dict(where: str, i: int, d: Any) -> Payload:
    at = f"{where}: payloads[{i}]"
    if not isinstance(d, dict):
        raise ProfileError(f"{at} must be a table ([[payloads]]), got {d!r}", field="payloads")
    unknown = set(d) - {"name", "mass", "body", "offset", "radius"}
    if unknown:
        raise ProfileError(f"{at}: unknown field(s) {sorted(unknown)}", field="payloads")
    mass = _number(at, d, "mass")
    _check_range(at, "mass", mass, *PAYLOAD_MASS_RANGE, "kg")
    body = d.get("body", "")
    if body not in PAYLOAD_BODIES:
        raise ProfileError(
            f"{at}: body {body!r} is not one of {', '.join(PAYLOAD_BODIES)}", field="body"
        )
    offset = d.get("offset", [0.0, 0.0, 0.0])
    if (
        not isinstance(offset, list | tuple)
        or len(offset) != 3
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in offset)
    ):
        raise ProfileError(f"{at}: offset must be 3 numbers [x, y, z] in m, got {offset!r}")
    if max(abs(v) for v in offset) > PAYLOAD_OFFSET_MAX:
        raise ProfileError(
            f"{at}: offset {list(offset)} m is further than {PAYLOAD_OFFSET_MAX} m from {body}",
            field="offset",
        )
    radius = _number(at, d, "radius", 0.10)
    _check_range(at, "radius", radius, 0.01, 0.5, "m")
    name = str(d.get("name", f"payload{i}"))
    return Payload(name, mass, body, tuple(float(v) for v in offset), radius)


def profile_from_dict(d: dict[str, Any], source: str = "") -> UserProfile:
    """Builds and validates a profile from a parsed TOML table.

    Args:
        d: The table (keys as in the module docstring).
        source: Where it came from, for error messages (a path or a name).

    Returns:
        The validated profile; missing link lengths default to Winter's fractions of height.

    Raises:
        ProfileError: A field is missing, of the wrong type, unknown or out of range.
    """
    if not isinstance(d, dict):
        raise ProfileError(f"profile {source!r}: expected a table, got {type(d).__name__}")
    name = str(d.get("name", source or "unnamed"))
    where = f"profile '{name}'"
    known = {"name", "description", "height", "mass", "thigh_length", "shank_length", "payloads"}
    unknown = set(d) - known
    if unknown:
        raise ProfileError(f"{where}: unknown field(s) {sorted(unknown)}; known: {sorted(known)}")
    height = _number(where, d, "height")
    _check_range(where, "height", height, *HEIGHT_RANGE, "m", _USER_RANGE)
    mass = _number(where, d, "mass")
    if mass != 0.0:
        _check_range(where, "mass", mass, *MASS_RANGE, "kg", _USER_RANGE)
    thigh = _number(where, d, "thigh_length", round(anth.THIGH_LENGTH * height, 4))
    _check_range(where, "thigh_length", thigh, *THIGH_RANGE, "m", _ADJUST_RANGE)
    shank = _number(where, d, "shank_length", round(anth.SHANK_LENGTH * height, 4))
    _check_range(where, "shank_length", shank, *SHANK_RANGE, "m", _ADJUST_RANGE)
    raw = d.get("payloads", [])
    if not isinstance(raw, list):
        raise ProfileError(f"{where}: payloads must be an array of tables ([[payloads]])")
    payloads = tuple(_payload_from_dict(where, i, p) for i, p in enumerate(raw))
    return UserProfile(name, height, mass, thigh, shank, payloads, str(d.get("description", "")))


def list_profiles() -> list[str]:
    """Names of the shipped profiles (``sim/profiles/*.toml``), sorted."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> UserProfile:
    """Loads a shipped profile by name, or any profile TOML by path.

    Raises:
        ProfileError: Unknown name, unreadable file, invalid TOML or invalid fields.
    """
    text = str(name_or_path)
    path = Path(text)
    if path.suffix != ".toml" and "/" not in text:
        path = PROFILE_DIR / f"{text}.toml"
        if not path.is_file():
            raise ProfileError(
                f"unknown profile {text!r}; shipped: {', '.join(list_profiles())}", field="name"
            )
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except OSError as exc:
        raise ProfileError(f"cannot read profile file {path}: {exc}", path=str(path)) from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:  # TOML is UTF-8 text
        raise ProfileError(f"profile file {path} is not valid TOML: {exc}", path=str(path)) from exc
    data.setdefault("name", path.stem)
    return profile_from_dict(data, source=str(path))


OPERATOR_PAYLOAD_BODY = "pelvis"
"""Where a payload set by the operator (console, ``profile`` command) rides [-]."""
OPERATOR_PAYLOAD_OFFSET = (-0.15, 0.0, 0.10)
"""Its position in the pelvis frame (a backpack) [m]."""


def with_operator_payload(base: UserProfile, mass: float) -> UserProfile:
    """``base`` carrying an operator payload of ``mass`` [kg] (``base`` itself for 0), named
    ``<profile>+<mass>kg``; ProfileError outside :data:`PAYLOAD_MASS_RANGE`."""
    lo, hi = PAYLOAD_MASS_RANGE
    if not (math.isfinite(mass) and lo <= mass <= hi):
        raise ProfileError(f"payload must lie in [{lo:g}, {hi:g}] kg, got {mass:g}", field="mass")
    if mass <= 0:
        return base
    extra = Payload("console", float(mass), OPERATOR_PAYLOAD_BODY, OPERATOR_PAYLOAD_OFFSET)
    return UserProfile(
        name=f"{base.name}+{mass:g}kg", height=base.height, mass=base.mass,
        thigh_length=base.thigh_length, shank_length=base.shank_length,
        payloads=(*base.payloads, extra), description=f"{base.description} + console payload",
    )  # fmt: skip
