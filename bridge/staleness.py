"""The device-side rules for plans: which to accept and which rung of the ladder applies.

Ladder, top to bottom: ``plan`` (a fresh accepted segment covers now) -> ``last`` (no new valid
plan; the last accepted segment still covers now) -> ``nominal`` (it ran out; the low-level
controller tracks its nominal reference) -> ``stand`` (the planner is lost: controlled stand,
PLANNER_LOST latched). Pure logic on device time and counters; no I/O, no control math.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    dt_min: float = 0.0005
    """Smallest accepted point spacing (half the 1 kHz control period) [s]."""
    dt_max: float = 0.5
    """Largest accepted point spacing (a nominal segment spans 0.4 s in one step) [s]."""
    max_span: float = 5.0
    """Longest accepted horizon (n - 1) dt (the LIP-MPC's is 3 s) [s]."""
    max_com_offset: float = 0.15
    """Largest distance, in either foot frame, between the plan's CoM at device time and the
    measured CoM (planners start their segments at the measured state: a few cm) [m]."""
    max_eta: float = 1.5
    """Largest |component| of any planned CoM relative to a foot (legs are about 0.9 m) [m]."""
    max_mu: float = 1.0
    """Largest |component| of any planned CoP relative to a foot (soles are 0.30 m) [m]."""

    def __post_init__(self) -> None:
        if not (self.max_lead > 0 and self.fresh_for > 0):
            raise ConfigError("GateConfig.max_lead and fresh_for must be > 0 s")
        if not 0 < self.dt_min <= self.dt_max or not self.max_span > 0:
            raise ConfigError(
                f"GateConfig needs 0 < dt_min <= dt_max and max_span > 0, got {self.dt_min}, "
                f"{self.dt_max}, {self.max_span}"
            )
        if not (self.max_com_offset > 0 and self.max_eta > 0 and self.max_mu > 0):
            raise ConfigError("GateConfig.max_com_offset, max_eta and max_mu must be > 0 m")


@dataclass(frozen=True)
class LivePlanner:
    """What the device knows of the live planner (the one whose heartbeat it follows)."""

    boot: str
    """Boot id of its heartbeat ("" if none heard: no plan is accepted in planner mode)."""
    source: str = ""
    """Controller its status reports ("" if not heard yet: any source passes) [-]."""


class PlanGate:
    """Accepts or rejects plans on arrival; remembers the last accepted one.

    Args:
        config: Acceptance limits.
    """

    def __init__(self, config: GateConfig | None = None) -> None:
        self.config = config or GateConfig()
        self.last: PlanSegment | None = None
        self._last_boot = ""
        self.not_before = -math.inf
        """Plans computed from states before this device time are refused (``before``): the
        time of the last reset or E-STOP [s]."""

    def reason_to_reject(
        self,
        plan: PlanSegment,
        boot: str,
        t_now: float,
        faults: int,
        live: LivePlanner | None = None,
        measured_eta: np.ndarray | None = None,
    ) -> str:
        """Why ``plan`` must be dropped at device time ``t_now`` [s]; "" if acceptable.

        Reasons: ``latched`` (a blocking fault is latched), ``boot`` (not from the live
        planner ``live``), ``source`` (a planner other than the live one says it runs),
        ``dt`` (point spacing or horizon outside the limits), ``stale`` (its whole horizon is
        already in the past), ``future`` (t0 too far ahead), ``out_of_order`` (same planner
        process, sequence not newer than the last accepted one), ``before`` (computed from a
        state older than the last reset or E-STOP, :meth:`forget`), ``implausible`` (a CoM or CoP
        out of physical bounds, or the CoM at ``t_now`` too far from ``measured_eta`` (6,)).
        ``live`` None (standalone device) and ``measured_eta`` None skip their checks.
        """
        if faults & BLOCKING_FAULTS:
            return "latched"
        if live is not None and boot != live.boot:
            return "boot"
        if live is not None and live.source and plan.source not in ("nominal", live.source):
            return "source"
        cfg = self.config
        if not cfg.dt_min <= plan.dt <= cfg.dt_max or (plan.n - 1) * plan.dt > cfg.max_span:
            return "dt"
        if plan.t_end < t_now:
            return "stale"
        if plan.t0 > t_now + cfg.max_lead:
            return "future"
        last = self.last
        if last is not None and boot == self._last_boot and plan.seq <= last.seq:
            return "out_of_order"
        if plan.stamp < self.not_before:
            return "before"
        if not self._plausible(plan, t_now, measured_eta):
            return "implausible"
        return ""

    def _plausible(self, plan: PlanSegment, t_now: float, measured: np.ndarray | None) -> bool:
        cfg = self.config
        if np.abs(plan.eta).max() > cfg.max_eta or np.abs(plan.mu).max() > cfg.max_mu:
            return False
        if measured is None:
            return True
        eta, _ = plan.sample(t_now)
        d = eta - measured
        worst = max(math.hypot(d[0], d[1], d[2]), math.hypot(d[3], d[4], d[5]))
        return worst <= cfg.max_com_offset

    def accept(self, plan: PlanSegment, boot: str) -> None:
        """Records ``plan`` as the last accepted segment."""
        self.last = plan
        self._last_boot = boot

    def forget(self, t_now: float | None = None) -> None:
        """Drops the last accepted segment (after a stop, e-stop or reset); with ``t_now``
        (device time [s]) also refuses every plan computed from a state before it. Why: the
        gate forgot the last sequence, so a plan computed just before a fall and delayed (a
        starved planner, the network) was accepted after the reset: it could arm the next
        walk with the falling walk's CoM."""
        self.last = None
        self._last_boot = ""
        if t_now is not None:
            self.not_before = max(self.not_before, t_now)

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
