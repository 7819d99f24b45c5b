"""Plain data exchanged between the planner, the exoskeleton and the console.

These types are pure data (numpy arrays and scalars) so that ``core`` stays free of I/O; the
bridge serialises them, the simulator produces :class:`ExoState`, the planners produce
:class:`PlanSegment`.

Conventions:
    * ``eta`` (output, 6): CoM relative to the left foot (x, y, z), then relative to the right
      foot (x, y, z) [m], both in the world-aligned yaw frame of each foot.
    * ``mu`` (input, 4): CoP relative to the left foot (x, y), then to the right foot (x, y) [m].
    * ``stance``: :data:`LEFT` (0) or :data:`RIGHT` (1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.errors import DataError

LEFT = 0
RIGHT = 1
ETA_DIM = 6
MU_DIM = 4


@dataclass(frozen=True)
class PlanSegment:
    """A timestamped CoM/CoP trajectory segment of N points on a uniform grid.

    The low-level controller picks the point matching its own clock, so a plan that arrives
    late still serves until its end.
    """

    t0: float
    """Device time of the first point [s]."""
    dt: float
    """Spacing of the points [s]."""
    eta: np.ndarray
    """(N, 6) planned CoM relative to left and right foot [m]."""
    mu: np.ndarray
    """(N, 4) planned CoP relative to left and right foot [m]."""
    source: str = "nominal"
    """Which planner produced it: a registry name of :mod:`core.planners` ("nominal", ...)."""
    status: str = "solved"
    """Solver status of the accepted solve."""
    seq: int = 0
    """Monotonic sequence number of the planner [-]."""
    stamp: float = 0.0
    """Device time of the state the plan was computed from [s]."""
    stance: int = LEFT
    """Stance foot at ``t0`` (LEFT/RIGHT)."""

    def __post_init__(self) -> None:
        eta = np.asarray(self.eta, dtype=float)
        mu = np.asarray(self.mu, dtype=float)
        if eta.ndim != 2 or eta.shape[1] != ETA_DIM:
            raise DataError(f"plan eta must have shape (N, 6), got {eta.shape}", shape=eta.shape)
        if mu.ndim != 2 or mu.shape[1] != MU_DIM or mu.shape[0] != eta.shape[0]:
            raise DataError(
                f"plan mu must have shape ({eta.shape[0]}, 4), got {mu.shape}", shape=mu.shape
            )
        if not (np.isfinite(eta).all() and np.isfinite(mu).all()):
            raise DataError("plan contains non-finite values; it is rejected")
        if not (self.dt > 0 and np.isfinite(self.dt) and np.isfinite(self.t0)):
            raise DataError(f"plan dt must be finite and > 0, got {self.dt}", dt=self.dt)
        object.__setattr__(self, "eta", eta)
        object.__setattr__(self, "mu", mu)

    @property
    def n(self) -> int:
        """Number of points N."""
        return int(self.eta.shape[0])

    @property
    def t_end(self) -> float:
        """Device time of the last point [s]."""
        return self.t0 + (self.n - 1) * self.dt

    def covers(self, t: float) -> bool:
        """Whether device time ``t`` [s] lies within the segment."""
        return self.t0 <= t <= self.t_end

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Linearly interpolated (eta, mu) at device time ``t`` [s], clamped to the ends."""
        s = (t - self.t0) / self.dt
        if s <= 0.0:
            return self.eta[0], self.mu[0]
        if s >= self.n - 1:
            return self.eta[-1], self.mu[-1]
        i = int(s)
        a = s - i
        return (
            (1.0 - a) * self.eta[i] + a * self.eta[i + 1],
            (1.0 - a) * self.mu[i] + a * self.mu[i + 1],
        )


@dataclass
class ExoState:
    """What the exoskeleton (simulated or real) reports every control tick."""

    t: float = 0.0
    """Device time [s]."""
    seq: int = 0
    """Tick counter [-]."""
    stance: int = LEFT
    """Current stance foot (LEFT/RIGHT)."""
    phase: float = 0.0
    """Time-based phase tau = (t - t0)/t_d in the current step [-]."""
    step_index: int = 0
    """Number of stance switches since the start [-]."""
    eta: np.ndarray = field(default_factory=lambda: np.zeros(ETA_DIM))
    """(6,) CoM relative to left foot (xyz) and right foot (xyz) [m]."""
    mu: np.ndarray = field(default_factory=lambda: np.zeros(MU_DIM))
    """(4,) CoP relative to left foot (xy) and right foot (xy) [m]."""
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) CoM in the world frame [m]."""
    cop: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) CoP in the world frame [m]."""
    foot_l: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) left sole centre in the world [m]."""
    foot_r: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) right sole centre in the world [m]."""
    force_l: float = 0.0
    """Left sole normal force [N]."""
    force_r: float = 0.0
    """Right sole normal force [N]."""
    base: np.ndarray = field(default_factory=lambda: np.array([0, 0, 0, 1, 0, 0, 0.0]))
    """(7,) pelvis position [m] and orientation quaternion (w, x, y, z)."""
    q: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """(12,) joint positions [rad]."""
    qd: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """(12,) joint velocities [rad/s]."""
    tau: np.ndarray = field(default_factory=lambda: np.zeros(12))
    """(12,) applied joint torques [N m]."""
    faults: int = 0
    """Latched fault bit mask (see :class:`Fault`) [-]."""
    mode: str = "idle"
    """Device mode: idle, standing, walking, stopping, estop, fallen."""


class Fault:
    """Bits of :attr:`ExoState.faults`; each latches until an explicit reset."""

    FALL = 1 << 0
    """CoM below threshold or trunk tilt past limit."""
    ESTOP = 1 << 1
    """Operator emergency stop."""
    PLANNER_LOST = 1 << 2
    """No planner heartbeat within the timeout."""
    STALE_PLAN = 1 << 3
    """Only stale plans arrived; fell back along the staleness ladder."""
    NONFINITE = 1 << 4
    """A non-finite command or measurement was rejected."""
    LIMIT = 1 << 5
    """A torque limit (the controller's clip or a drive's own) saturated persistently."""
    QP_FAILURE = 1 << 6
    """The planner reported failed solves."""
