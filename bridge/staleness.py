"""The device-side rules for plans: which to accept and which rung of the ladder applies.

Ladder, top to bottom: ``plan`` (a fresh accepted segment covers now) -> ``last`` (no new valid
plan; the last accepted segment still covers now) -> ``nominal`` (it ran out; the low-level
controller tracks its nominal reference) -> ``stand`` (the planner is lost: controlled stand,
PLANNER_LOST latched). Pure logic on device time and counters; no I/O, no control math.
"""

from __future__ import annotations

from dataclasses import dataclass

from core.errors import ConfigError
from core.types import Fault, PlanSegment

BLOCKING_FAULTS = Fault.FALL | Fault.ESTOP | Fault.PLANNER_LOST
"""Faults that refuse new plans and walking until an operator reset."""


@dataclass(frozen=True)
class GateConfig:
    """Acceptance limits for incoming plans."""

    max_lead: float = 0.5
    """Largest accepted t0 ahead of device time; beyond it the clocks disagree [s]."""
    fresh_for: float = 0.05
    """A plan stamped within this of device time counts as fresh (ladder rung ``plan``) [s]."""

    def __post_init__(self) -> None:
        if not (self.max_lead > 0 and self.fresh_for > 0):
            raise ConfigError("GateConfig.max_lead and fresh_for must be > 0 s")


class PlanGate:
    """Accepts or rejects plans on arrival; remembers the last accepted one.

    Args:
        config: Acceptance limits.
    """

    def __init__(self, config: GateConfig | None = None) -> None:
        self.config = config or GateConfig()
        self.last: PlanSegment | None = None
        self._last_boot = ""

    def reason_to_reject(self, plan: PlanSegment, boot: str, t_now: float, faults: int) -> str:
        """Why ``plan`` must be dropped at device time ``t_now`` [s]; "" if acceptable.

        Reasons: ``latched`` (a blocking fault is latched), ``stale`` (its whole horizon is
        already in the past), ``future`` (t0 too far ahead), ``out_of_order`` (same planner
        process, sequence not newer than the last accepted one).
        """
        if faults & BLOCKING_FAULTS:
            return "latched"
        if plan.t_end < t_now:
            return "stale"
        if plan.t0 > t_now + self.config.max_lead:
            return "future"
        last = self.last
        if last is not None and boot == self._last_boot and plan.seq <= last.seq:
            return "out_of_order"
        return ""

    def accept(self, plan: PlanSegment, boot: str) -> None:
        """Records ``plan`` as the last accepted segment."""
        self.last = plan
        self._last_boot = boot

    def forget(self) -> None:
        """Drops the last accepted segment (after a stop, e-stop or reset)."""
        self.last = None
        self._last_boot = ""

    def rung(self, t_now: float, planner_lost: bool) -> str:
        """The ladder rung at device time ``t_now`` [s]: plan, last, nominal or stand."""
        if planner_lost:
            return "stand"
        last = self.last
        if last is None or t_now > last.t_end:
            return "nominal"
        if t_now - last.stamp <= self.config.fresh_for:
            return "plan"
        return "last"
