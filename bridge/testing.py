"""Small stand-ins for the device and the planner, for bridge tests, benchmarks and the
conformance check. They move numbers the way the real ones do (1 kHz ticks, 10 ms plans of N
points stamped with the state time) but compute nothing of interest."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from core.errors import ConfigError, FaultError
from core.types import ExoState, Fault, PlanSegment


class FakeExoskeleton:
    """A backend with the SimulatedExoskeleton-like interface and trivial dynamics.

    Modes: idle -> walking (start) -> stopping (stop) -> standing after ``stop_time``; estop
    latches ESTOP until reset. Plans are recorded, not tracked.

    Args:
        dt: Control period [s].
        stop_time: Time from stop to standing [s].
    """

    def __init__(self, dt: float = 0.001, stop_time: float = 0.3) -> None:
        self.dt = dt
        self.stop_time = stop_time
        self.mode = "idle"
        self.faults = 0
        self.seq = 0
        self.plans: list[PlanSegment] = []
        self.commands: list[tuple[str, dict[str, Any]]] = []
        self.speed = 0.15
        self._stop_at = math.inf
        self._q = np.zeros(12)

    @property
    def t(self) -> float:
        """Device time [s]."""
        return self.seq * self.dt

    def tick(self) -> ExoState:
        """Advances one period."""
        self.seq += 1
        t = self.t
        if self.mode in ("stopping", "estop") and t >= self._stop_at:
            self.mode = "standing"  # an E-STOP's latch stays in the faults
        phase = (t % 1.0) if self.mode == "walking" else 0.0
        self._q[:] = 0.1 * math.sin(2 * math.pi * t) if self.mode == "walking" else 0.0
        eta = np.array([0.0, 0.08, 0.83, 0.0, -0.08, 0.83]) + 0.01 * math.sin(t)
        return ExoState(
            t=t,
            seq=self.seq,
            stance=int(t) % 2,
            phase=phase,
            step_index=int(t),
            eta=eta,
            mu=np.zeros(4),
            com=np.array([0.0, 0.0, 0.83]),
            q=self._q.copy(),
            force_l=700.0,
            force_r=700.0,
            faults=self.faults,
            mode=self.mode,
        )

    def submit_plan(self, plan: PlanSegment) -> None:
        """Records a plan."""
        self.plans.append(plan)

    def profiles(self) -> list[str]:
        """The profiles the stand-in can "load" (recorded, nothing changes)."""
        return ["default", "other"]

    def command(self, kind: str, **kwargs: Any) -> None:
        """start/stop/estop/reset/set_speed/set_step_length/push/profile."""
        self.commands.append((kind, kwargs))
        if kind == "start":
            if self.faults:
                raise FaultError("fake device: faults latched, reset first")
            self.mode = "walking"
        elif kind == "stop":
            if self.mode == "walking":
                self.mode, self._stop_at = "stopping", self.t + self.stop_time
        elif kind == "estop":  # as the simulated device: a controlled stop if it walks
            self.faults |= Fault.ESTOP
            if self.mode == "walking":
                self.mode, self._stop_at = "estop", self.t + self.stop_time
            elif self.mode == "stopping":
                self.mode = "estop"
        elif kind == "reset":
            if self.mode in ("walking", "stopping", "estop"):
                raise FaultError("fake device: stop and wait for standing before reset")
            self.mode, self.faults = "idle", 0
        elif kind == "set_speed":
            if not 0.0 < kwargs["value"] <= 0.5:
                raise ConfigError(f"walk speed {kwargs['value']} m/s outside (0, 0.5]")
            self.speed = kwargs["value"]


class FakePlanner:
    """A planner returning N points of the last state's eta/mu (no optimisation).

    Args:
        n: Points per plan [-].
        dt: Point spacing [s].
        source: Reported planner name.
    """

    def __init__(self, n: int = 20, dt: float = 0.02, source: str = "ddpc") -> None:
        self.n, self.dt, self.source = n, dt, source
        self.observed = 0

    def observe(self, state: ExoState) -> None:
        """Counts states."""
        self.observed += 1

    def plan(self, state: ExoState) -> PlanSegment:
        """A constant segment from the state's time."""
        return PlanSegment(
            t0=state.t,
            dt=self.dt,
            eta=np.tile(state.eta, (self.n, 1)),
            mu=np.tile(state.mu, (self.n, 1)),
            source=self.source,
            stance=state.stance,
        )

    def configure(self, kind: str, **args: object) -> str:
        """``set_horizon`` (n: points) is the one setting of the stand-in planner."""
        if kind != "set_horizon":
            raise ConfigError(f"fake planner: unknown setting {kind!r}; use set_horizon")
        n = args.get("n")
        if not isinstance(n, int) or not 1 <= n <= 1000:
            raise ConfigError(f"fake planner: horizon n must be an int in [1, 1000], got {n!r}")
        self.n = n
        return f"horizon {n}"
