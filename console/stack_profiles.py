"""User profiles for the console: the shipped ones, with an optional payload on the pelvis.

A payload chosen in the page becomes a derived profile TOML in the data folder (the device
loads profiles by name or path), named ``<profile>+<mass>kg``.
"""

from __future__ import annotations

from pathlib import Path

from console.backend import ProfileInfo
from console.stack_data import write_atomic
from core.errors import ConfigError
from sim.model import build_model
from sim.profile import PAYLOAD_MASS_RANGE, Payload, UserProfile, list_profiles, load_profile

PAYLOAD_BODY = "pelvis"
"""Where a console payload rides [-]."""
PAYLOAD_OFFSET = (-0.15, 0.0, 0.10)
"""Its position in the pelvis frame (a backpack) [m]."""


def profile_params(p: UserProfile) -> dict[str, float | str]:
    """What the page shows of a profile, keys with units."""
    return {
        "description": p.description,
        "height [m]": p.height,
        "mass [kg]": p.mass,
        "thigh [m]": round(p.thigh_length, 4),
        "shank [m]": round(p.shank_length, 4),
        "payloads [kg]": p.payload_mass,
    }


def to_toml(p: UserProfile) -> str:
    """TOML text of a profile (the format sim.profile reads)."""
    lines = [
        f'name = "{p.name}"', f'description = "{p.description}"', f"height = {p.height!r}",
        f"mass = {p.mass!r}", f"thigh_length = {p.thigh_length!r}",
        f"shank_length = {p.shank_length!r}",
    ]  # fmt: skip
    for pl in p.payloads:
        offset = ", ".join(repr(float(x)) for x in pl.offset)
        lines += ["", "[[payloads]]", f'name = "{pl.name}"', f"mass = {pl.mass!r}"]
        lines += [f'body = "{pl.body}"', f"offset = [{offset}]", f"radius = {pl.radius!r}"]
    return "\n".join(lines) + "\n"


class ProfileBook:
    """Shipped profiles plus payload variants written under ``directory``."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._mjcf: dict[str, str] = {}

    def names(self) -> list[str]:
        """The shipped profiles."""
        return list_profiles()

    def info(self, name: str, payload_kg: float) -> ProfileInfo:
        """A profile with ``payload_kg`` added (ConfigError for unknown names or masses)."""
        if name not in self.names():
            raise ConfigError(f"unknown profile {name!r}; pick one of {self.names()}")
        lo, hi = PAYLOAD_MASS_RANGE
        if not lo <= payload_kg <= hi:
            raise ConfigError(f"payload must lie in [{lo:g}, {hi:g}] kg, got {payload_kg:g}")
        return ProfileInfo(name, profile_params(load_profile(name)), float(payload_kg))

    def load(self, info: ProfileInfo) -> UserProfile:
        """The UserProfile of ``info``, payload included."""
        base = load_profile(info.name)
        if info.payload_kg <= 0:
            return base
        extra = Payload("console", info.payload_kg, PAYLOAD_BODY, PAYLOAD_OFFSET)
        return UserProfile(
            name=f"{base.name}+{info.payload_kg:g}kg", height=base.height, mass=base.mass,
            thigh_length=base.thigh_length, shank_length=base.shank_length,
            payloads=(*base.payloads, extra), description=f"{base.description} + console payload",
        )  # fmt: skip

    def path(self, info: ProfileInfo) -> str:
        """What the device's profile command takes: a shipped name or a written TOML path."""
        if info.payload_kg <= 0:
            return info.name
        p = self.load(info)
        path = self.directory / f"{p.name}.toml"
        write_atomic(path, to_toml(p).encode())
        load_profile(path)  # the device will read it: fail here first if it is malformed
        return str(path)

    def mjcf_path(self, info: ProfileInfo) -> str:
        """The MJCF of the profile's model (for the 3D view), built once per profile."""
        key = f"{info.name}+{info.payload_kg:g}"
        if key not in self._mjcf:
            self._mjcf[key] = str(build_model(self.load(info)).mjcf_path)
        return self._mjcf[key]
