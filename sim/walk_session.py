"""One closed-loop walking run: start, tick at 1 kHz, optional planner at 100 Hz, metrics.

The planner hook is how other controllers plug in (``ddpc walk --controller lip|ddpc``): a
callable taking the latest :class:`core.types.ExoState` and returning a
:class:`core.types.PlanSegment` (or ``None`` to keep the previous plan / the nominal). It is
called every ``planner_period`` of device time; the plan it returns is handed to the
exoskeleton at once (no simulated latency unless the planner stamps it so).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from core.errors import ConfigError
from core.types import LEFT, ExoState, PlanSegment
from sim.exoskeleton import SimulatedExoskeleton
from sim.gait import SINGLE
from sim.metrics import MetricsRecorder, WalkMetrics

Planner = Callable[[ExoState], PlanSegment | None]
"""Planner hook: latest state -> plan segment (or None)."""


@dataclass(frozen=True)
class SessionConfig:
    """How long and how a run goes."""

    duration: float = 11.0
    """Device time of the run from the start command [s]."""
    planner_period: float = 0.01
    """Period of the planner hook [s] (100 Hz)."""
    stop_on_fall: bool = True
    """End the run as soon as the fall detector latches [-]."""

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ConfigError(f"SessionConfig.duration must be > 0 s, got {self.duration}")
        if not self.planner_period > 0:
            raise ConfigError("SessionConfig.planner_period must be > 0 s")


def walk_session(
    exo: SimulatedExoskeleton,
    config: SessionConfig | None = None,
    planner: Planner | None = None,
    on_tick: Callable[[ExoState], None] | None = None,
) -> WalkMetrics:
    """Starts walking and runs for ``config.duration`` of device time (or until a fall).

    Args:
        exo: The exoskeleton, standing (idle or standing mode).
        config: Duration, planner period, fall handling.
        planner: Optional planner hook called every ``planner_period``.
        on_tick: Optional callback receiving every tick's state (e.g. a recorder).

    Returns:
        The run's metrics.
    """
    cfg = config or SessionConfig()
    rec = MetricsRecorder(exo.dt)
    n_ticks = round(cfg.duration / exo.dt)
    every = max(1, round(cfg.planner_period / exo.dt))
    exo.command("start")
    n_touch = len(exo.touchdowns)
    wall0 = time.perf_counter()
    state: ExoState | None = None
    for k in range(n_ticks):
        if planner is not None and state is not None and k % every == 0:
            plan = planner(state)
            if plan is not None:
                exo.submit_plan(plan)
        state = exo.tick()
        if on_tick is not None:
            on_tick(state)
        ctl = exo.ctl
        mu = exo.judged.mu  # the true CoP where the controller reads estimates
        cop = mu[0:2] if state.stance == LEFT else mu[2:4]
        rec.tick(
            state.mode in ("walking", "stopping", "estop"),
            ctl.segment.kind == SINGLE,
            cop,
            ctl.y_act,
            ctl.targets.y,
            state.tau,
            state.stance,
            exo.plant.drive_cut_view,
        )
        while n_touch < len(exo.touchdowns):
            rec.touchdown(*exo.touchdowns[n_touch])
            n_touch += 1
        if state.mode == "fallen":
            rec.fall()
            if cfg.stop_on_fall:
                break
    return rec.result(time.perf_counter() - wall0)
