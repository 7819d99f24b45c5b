"""Zenoh key expressions of one exoskeleton, namespaced by its device id.

Every stream of a device lives under ``exo/<device_id>/``, so several devices on one Zenoh
network never mix: a node subscribes to its own device's keys only, and decoders also check the
``device`` field carried inside each message.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from core.errors import ConfigError

_ID_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
NODE_DEVICE = "device"
NODE_PLANNER = "planner"
NODE_CONSOLE = "console"


def check_name(value: str, what: str) -> str:
    """Returns ``value`` if it is a safe key-expression chunk, else raises ConfigError.

    Args:
        value: A device id or node name.
        what: What the value is, for the error message.
    """
    if not isinstance(value, str) or not _ID_RE.match(value):
        raise ConfigError(
            f"{what} {value!r} is invalid: use 1-64 letters, digits, '_' or '-' "
            "(no '/', '*', '$', '?', '#')",
            value=value,
        )
    return value


@dataclass(frozen=True)
class DeviceKeys:
    """The key expressions of one device."""

    device_id: str
    """Device id, one key-expression chunk [-]."""

    def __post_init__(self) -> None:
        check_name(self.device_id, "device id")

    @property
    def root(self) -> str:
        """``exo/<device_id>``."""
        return f"exo/{self.device_id}"

    @property
    def state(self) -> str:
        """Device state stream (device publishes, 1 kHz or decimated)."""
        return f"{self.root}/state"

    @property
    def plan(self) -> str:
        """Plan segments (planner publishes, 100 Hz)."""
        return f"{self.root}/plan"

    @property
    def cmd(self) -> str:
        """Operator commands (console publishes, device subscribes)."""
        return f"{self.root}/cmd"

    @property
    def lane(self) -> str:
        """The E-STOP/stop lane: ``estop`` and ``stop`` commands on their own subscriber,
        never queued behind other commands (console publishes at REAL_TIME priority)."""
        return f"{self.root}/estop"

    @property
    def ack(self) -> str:
        """Command acknowledgements (device publishes)."""
        return f"{self.root}/ack"

    @property
    def planner_cmd(self) -> str:
        """Planner settings (console publishes, planner subscribes)."""
        return f"{self.root}/planner/cmd"

    @property
    def planner_ack(self) -> str:
        """Acknowledgements of planner settings (planner publishes)."""
        return f"{self.root}/planner/ack"

    def status(self, node: str) -> str:
        """Status (counters, mode) of ``node``."""
        return f"{self.root}/status/{check_name(node, 'node name')}"

    def heartbeat(self, node: str) -> str:
        """Application heartbeat of ``node``."""
        return f"{self.root}/heartbeat/{check_name(node, 'node name')}"

    @property
    def all_status(self) -> str:
        """Wildcard over the status of every node."""
        return f"{self.root}/status/*"

    @property
    def all_heartbeats(self) -> str:
        """Wildcard over the heartbeat of every node."""
        return f"{self.root}/heartbeat/*"

    @property
    def everything(self) -> str:
        """Wildcard over every stream of the device."""
        return f"{self.root}/**"
