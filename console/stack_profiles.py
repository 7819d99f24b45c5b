"""User profiles for the console: the shipped ones, with an optional payload on the pelvis.

A payload chosen in the page rides on the pelvis (:func:`sim.profile.with_operator_payload`):
the device gets the profile's name and the payload's mass and builds the same variant itself
(it never reads a path from the wire); the planner's nominal gait and the 3D view use a derived
profile TOML in the data folder, named ``<profile>+<mass>kg``.
"""

from __future__ import annotations

from pathlib import Path

from console.backend import ProfileInfo
from console.stack_data import write_atomic
from core.errors import ConfigError
from sim.model import build_model
from sim.profile import (
    PAYLOAD_MASS_RANGE,
    UserProfile,
    list_profiles,
    load_profile,
    with_operator_payload,
)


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
        """The UserProfile of ``info``, payload included (as the device builds it)."""
        return with_operator_payload(load_profile(info.name), info.payload_kg)

    def path(self, info: ProfileInfo) -> str:
        """What the device's profile command takes: a shipped name or a written TOML path."""
        if info.payload_kg <= 0:
            return info.name
        p = self.load(info)
        path = self.directory / f"{p.name}.toml"
        write_atomic(path, to_toml(p).encode())
        load_profile(path)  # the device will read it: fail here first if it is malformed
        return str(path)

    def planner_args(self, info: ProfileInfo) -> dict[str, str]:
        """How the planner's ``apply`` names the profile: a shipped name, or a payload variant
        by content (its TOML text), never a path."""
        if info.payload_kg <= 0:
            return {"profile": info.name}
        return {"profile_toml": to_toml(self.load(info))}

    def mjcf_path(self, info: ProfileInfo) -> str:
        """The MJCF of the profile's model (for the 3D view), built once per profile."""
        key = f"{info.name}+{info.payload_kg:g}"
        if key not in self._mjcf:
            self._mjcf[key] = str(build_model(self.load(info)).mjcf_path)
        return self._mjcf[key]
