"""Settings of the device node and the interface of the backends it drives."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

from bridge.liveness import HEARTBEAT_PERIOD, HEARTBEAT_TIMEOUT
from bridge.staleness import GateConfig
from core.errors import ConfigError
from core.types import ExoState, PlanSegment


class ExoBackend(Protocol):
    """What the device node drives (SimulatedExoskeleton or a real device's adapter)."""

    dt: float
    """Control period [s]."""

    def tick(self) -> ExoState:
        """Advances one control period and returns the measured state."""

    def submit_plan(self, plan: PlanSegment) -> None:
        """Hands an accepted plan segment to the low-level controller."""

    def command(self, kind: str, **kwargs: Any) -> None:
        """Executes start/stop/estop/reset/set_speed/set_step_length/push/profile.

        ``push`` gets force [N], duration [s], direction (3); ``profile`` gets name (one of
        :meth:`profiles`) and payload [kg]. Raises a :class:`core.errors.DdpcError` subclass
        when refused.
        """

    def profiles(self) -> list[str]:
        """The user profiles this device can load by name (the only ones the wire may ask)."""


@dataclass(frozen=True)
class PushLimits:
    """What a ``push`` command may ask of the device (sources: the console allows 200 N for
    2 s; the paper's staircase reaches 32 N in 30 s)."""

    max_force: float = 300.0
    """Largest force of one push, and of all acting pushes together [N]."""
    max_duration: float = 2.0
    """Longest push [s]."""
    max_active: int = 4
    """Pushes acting at once at most [-]."""
    modes: tuple[str, ...] = ("walking", "standing")
    """Device modes in which a push is accepted (never idle, stopping, estop or fallen)."""

    def __post_init__(self) -> None:
        if not (self.max_force > 0 and self.max_duration > 0 and self.max_active >= 1):
            raise ConfigError(
                "PushLimits need max_force > 0 N, max_duration > 0 s and max_active >= 1"
            )


@dataclass(frozen=True)
class ExoNodeConfig:
    """Settings of the device node."""

    device_id: str
    """Device id; namespaces every key [-]."""
    require_planner: bool = True
    """Planner mode: walk only on valid plans and supervise the planner heartbeat [-]."""
    state_decimation: int = 1
    """Publish every k-th state (1 = every tick, 1 kHz for the sim) [-]."""
    speed: float = 1.0
    """Wall-clock pacing factor; 2.0 runs twice as fast as real time, inf unpaced [-]."""
    max_lag: float = 0.05
    """Behind the wall clock by more than this, the pacing re-synchronises (counted) [s]."""
    heartbeat_period: float = HEARTBEAT_PERIOD
    """Period of the device heartbeat [s]."""
    status_period: float = 0.2
    """Period of the status (counters) message [s]."""
    planner_timeout: float = HEARTBEAT_TIMEOUT
    """Planner heartbeat age beyond which it is lost: controlled stand, PLANNER_LOST [s]."""
    gate: GateConfig = field(default_factory=GateConfig)
    """Plan acceptance limits."""
    codec: str = "msgpack"
    """Wire codec: "msgpack" (default) or "json" (naive, benchmark only)."""
    record_round_trips: bool = False
    """Measure state-publish to plan-arrival wall time per plan (benchmark) [-]."""
    push: PushLimits = field(default_factory=PushLimits)
    """Limits of pushes asked over the wire."""
    queue_max: int = 64
    """Commands (other than estop/stop) waiting at most; more are refused [-]."""
    cmds_per_tick: int = 8
    """Queued commands run per control tick at most (the lane always runs whole) [-]."""

    def __post_init__(self) -> None:
        if self.state_decimation < 1:
            raise ConfigError(f"state_decimation must be >= 1, got {self.state_decimation}")
        if not self.speed > 0:
            raise ConfigError(f"speed factor must be > 0 (inf: unpaced), got {self.speed}")
        if self.queue_max < 1 or self.cmds_per_tick < 1:
            raise ConfigError("ExoNodeConfig.queue_max and cmds_per_tick must be >= 1")
        for name in ("max_lag", "heartbeat_period", "status_period", "planner_timeout"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"ExoNodeConfig.{name} must be > 0 s")
