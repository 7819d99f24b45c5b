"""What a planner hook measured over a run: QP solve and cycle times, failures, G rebuilds."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.result import PlanResult


@dataclass
class PlannerStats:
    """What a hook measured over a run."""

    solve_ms: list[float] = field(default_factory=list)
    """OSQP update + solve time of every QP [ms]."""
    cycle_ms: list[float] = field(default_factory=list)
    """Wall time of every hook call that planned [ms]."""
    failures: int = 0
    """QPs not solved (the last accepted plan kept) [-]."""
    statuses: dict[str, int] = field(default_factory=dict)
    """Count of each failure status [-]."""
    rebuilds: int = 0
    """Online G rebuilds swapped in [-]."""
    rebuild_ms: list[float] = field(default_factory=list)
    """Wall time of each background rebuild (fit + QP setup) [ms]."""
    rebuild_errors: list[str] = field(default_factory=list)
    """Why rebuilds failed (the old G kept) [-]."""

    def record(self, res: PlanResult, cycle_s: float) -> None:
        """Adds one planning step."""
        self.solve_ms.append(1e3 * res.solve_time)
        self.cycle_ms.append(1e3 * cycle_s)
        if not res.ok:
            self.failures += 1
            self.statuses[res.status] = self.statuses.get(res.status, 0) + 1

    def as_dict(self) -> dict:
        """The JSON fields of ``ddpc walk`` and the experiments."""
        def q(x: list[float], p: float) -> float | None:
            return float(np.percentile(x, p)) if x else None
        return {
            "qp_solve_ms_median": q(self.solve_ms, 50), "qp_solve_ms_p99": q(self.solve_ms, 99),
            "qp_failures": self.failures, "qp_solves": len(self.solve_ms),
            "qp_failure_statuses": dict(self.statuses),
            "planner_cycle_ms_median": q(self.cycle_ms, 50),
            "planner_cycle_ms_p99": q(self.cycle_ms, 99),
            "planner_cycle_ms_max": max(self.cycle_ms) if self.cycle_ms else None,
            "g_rebuilds": self.rebuilds,
            "g_rebuild_ms_median": q(self.rebuild_ms, 50),
            "g_rebuild_errors": list(self.rebuild_errors),
        }
