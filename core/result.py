"""The typed outcome of one planning step, shared by the DDPC and LIP-MPC planners."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import SolverError
from core.types import ETA_DIM, LEFT, MU_DIM, PlanSegment

__all__ = ["PlanResult"]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """One planning step: the accepted plan, or a typed failure.

    A failed step carries NaN plans (so nothing downstream can use them by accident) and the
    OSQP status; :meth:`raise_for_status` turns it into a :class:`SolverError`.
    """

    status: str
    """OSQP status text; only "solved" is accepted."""
    ok: bool
    """Whether the plan was accepted."""
    mu: np.ndarray
    """(N, 4) planned CoP relative to left and right foot [m] (NaN on failure)."""
    eta: np.ndarray
    """(N, 6) planned CoM relative to left and right foot [m] (NaN on failure)."""
    cost: float
    """Value of the eq. 6 objective at the plan (NaN on failure) [-]."""
    iterations: int
    """Solver iterations [-]."""
    solve_time: float
    """Time of the QP update and solve [s]."""
    step_time: float
    """Time of the whole step: building q and bounds, solve, unpacking [s]."""
    pri_res: float
    """Primal residual reported by the solver [-]."""
    dua_res: float
    """Dual residual reported by the solver [-]."""
    slack_max: float
    """Largest violation of the (soft) CoM bounds [m]."""
    dt: float
    """Spacing of the plan points [s]."""
    source: str = "ddpc"
    """Planner that produced it: "ddpc" or "lip"."""
    stamp: float = 0.0
    """Device time of the state the plan was computed from [s]."""

    @property
    def n(self) -> int:
        """Number of plan points N."""
        return int(self.mu.shape[0])

    def raise_for_status(self) -> PlanResult:
        """Returns self when accepted; raises SolverError naming the status otherwise."""
        if not self.ok:
            raise SolverError(
                f"{self.source} planner: QP not solved (OSQP status '{self.status}' after "
                f"{self.iterations} iterations); keep the previous plan or fall back",
                status=self.status,
                iterations=self.iterations,
                source=self.source,
            )
        return self

    def to_segment(self, t0: float, seq: int = 0, stance: int = LEFT) -> PlanSegment:
        """The accepted plan as a :class:`PlanSegment` starting at device time ``t0`` [s].

        Raises:
            SolverError: The step failed.
        """
        self.raise_for_status()
        return PlanSegment(
            t0=t0,
            dt=self.dt,
            eta=self.eta,
            mu=self.mu,
            source=self.source,
            status=self.status,
            seq=seq,
            stamp=self.stamp,
            stance=stance,
        )

    @classmethod
    def failure(
        cls,
        status: str,
        n: int,
        dt: float,
        source: str,
        iterations: int = 0,
        solve_time: float = 0.0,
        step_time: float = 0.0,
        stamp: float = 0.0,
    ) -> PlanResult:
        """A failed step with NaN plans."""
        nan = float("nan")
        return cls(
            status=status,
            ok=False,
            mu=np.full((n, MU_DIM), nan),
            eta=np.full((n, ETA_DIM), nan),
            cost=nan,
            iterations=iterations,
            solve_time=solve_time,
            step_time=step_time,
            pri_res=nan,
            dua_res=nan,
            slack_max=nan,
            dt=dt,
            source=source,
            stamp=stamp,
        )
