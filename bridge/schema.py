"""Version 1 of the wire schema: msgspec Structs, one per stream.

Numeric arrays travel as little-endian float64 byte strings (``<f8``); their expected lengths
are declared in ``ARRAYS`` of each struct so decoders can check shapes before building numpy
views. Every message carries ``v`` (the schema version) and ``device`` (the device id it
belongs to). Encoding/decoding with validation lives in :mod:`bridge.codec`.
"""

from __future__ import annotations

from typing import ClassVar

import msgspec

SCHEMA_VERSION = 1
"""Wire schema version; a decoder rejects any other value."""

MAX_PLAN_POINTS = 4096
"""Largest accepted plan length N [-]."""

N_JOINTS = 12
"""Actuated joints of the lower-body exoskeleton [-]."""

MODES = frozenset({"idle", "standing", "walking", "stopping", "estop", "fallen"})
"""Device modes a state or heartbeat may report."""


def plan_sources() -> tuple[str, ...]:
    """Planners a plan segment may come from: the names of the planner registry
    (:func:`core.planners.names`; every process of the stack registers the same ones)."""
    from core import planners

    return planners.names()


COMMAND_KINDS = frozenset(
    {"start", "stop", "estop", "reset", "set_speed", "set_step_length", "push", "profile", "ping"}
)
"""Operator commands. ``ping`` does nothing but is acknowledged (liveness/conformance)."""


class StateWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Exoskeleton state, one per control tick (see :class:`core.types.ExoState`)."""

    ARRAYS: ClassVar[dict[str, int]] = {
        "eta": 6,
        "mu": 4,
        "com": 3,
        "cop": 2,
        "foot_l": 3,
        "foot_r": 3,
        "base": 7,
        "q": N_JOINTS,
        "qd": N_JOINTS,
        "tau": N_JOINTS,
    }
    v: int
    device: str
    t: float
    seq: int
    stance: int
    phase: float
    step_index: int
    eta: bytes
    mu: bytes
    com: bytes
    cop: bytes
    foot_l: bytes
    foot_r: bytes
    force_l: float
    force_r: float
    base: bytes
    q: bytes
    qd: bytes
    tau: bytes
    faults: int
    mode: str


class PlanWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A CoM/CoP plan segment (see :class:`core.types.PlanSegment`)."""

    v: int
    device: str
    seq: int
    stamp: float
    t0: float
    dt: float
    n: int
    stance: int
    eta: bytes
    mu: bytes
    source: str
    status: str
    boot: str
    solve_ms: float


class CommandWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """An operator command; the device answers every one with an :class:`AckWire`."""

    v: int
    device: str
    id: int
    kind: str
    sender: str = ""
    value: float = 0.0
    duration: float = 0.0
    direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)
    profile: str = ""


ConfigValue = bool | int | float | str | list[float | str]
"""A planner setting's value (scalars, diagonals, names)."""


class PlannerCommandWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A setting for the planner (controller, hyperparameters, model), applied between two
    planning cycles and answered by an :class:`AckWire` on the planner's ack key."""

    v: int
    device: str
    id: int
    kind: str
    args: dict[str, ConfigValue] = {}
    sender: str = ""
    blob: bytes = b""
    """Content the setting carries (``apply``: the G snapshot, the bytes of its .npz file;
    empty: none) [bytes]."""


class AckWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The device's answer to command ``id``."""

    v: int
    device: str
    id: int
    ok: bool
    message: str
    node: str


class HeartbeatWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Application heartbeat of a node (every ~20 ms)."""

    v: int
    device: str
    node: str
    boot: str
    seq: int
    wall: float
    t: float
    mode: str
    faults: int


class PlannerConfigWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What a planner runs, in its own status: how a client confirms a setting took effect."""

    seq: int
    """Sequence number of the last configuration request taken (its ``seq`` argument; 0 for
    the start-up configuration)."""
    state: str
    """"building" (that request is being built), "applied" or "failed"."""
    controller: str
    """Controller in force."""
    model_id: str = ""
    """G snapshot in force ("" for none)."""
    digest: str = ""
    """Digest of the hyperparameters in force."""
    error: str = ""
    """Why the last request failed ("" when it did not); the previous planner runs on."""


class StatusWire(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Slower status of a node: counters and free-form info."""

    v: int
    device: str
    node: str
    boot: str
    seq: int
    wall: float
    t: float
    mode: str
    faults: int
    counters: dict[str, int] = {}
    info: dict[str, str] = {}
    config: PlannerConfigWire | None = None
    """A configurable planner's report of what it runs (None from other nodes)."""


class VersionProbe(msgspec.Struct):
    """Reads only ``v`` (unknown fields ignored) to tell a wrong version from garbage."""

    v: int
