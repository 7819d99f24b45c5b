"""External pushes on the torso: single impulses and the paper's growing staircase.

Pure math: a :class:`PushSchedule` maps device time to the force [N] (world frame) that the
plant applies at the torso's centre of mass. The paper's disturbance (section V) is a force
along -x of 5 N that grows by 3 N every 3 s: :meth:`PushSchedule.paper`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError


def _vec3(name: str, value) -> tuple[float, float, float]:
    v = tuple(float(x) for x in value)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{name} must be 3 finite numbers, got {value!r}", field=name)
    return v  # type: ignore[return-value]


@dataclass(frozen=True)
class Push:
    """A constant force held for a while (a short one is an impulse)."""

    start: float
    """Device time it begins [s]."""
    duration: float
    """How long it lasts [s]."""
    force: tuple[float, float, float]
    """Force in the world frame [N]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _vec3("push force", self.force))
        if not (math.isfinite(self.start) and math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(
                f"push start/duration must be finite with duration > 0, got "
                f"start={self.start}, duration={self.duration}", field="duration"
            )

    @property
    def impulse(self) -> float:
        """Magnitude of the impulse it delivers [N s]."""
        return float(np.linalg.norm(self.force)) * self.duration


@dataclass(frozen=True)
class Staircase:
    """A force that starts at ``initial`` and grows by ``increment`` every ``period``."""

    start: float
    """Device time it begins [s]."""
    initial: float
    """Magnitude during the first period [N]."""
    increment: float
    """Growth per period [N]."""
    period: float
    """Length of each step of the staircase [s]."""
    direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)
    """Unit direction in the world frame [-]."""
    stop: float = math.inf
    """Device time it ends [s]."""

    def __post_init__(self) -> None:
        d = np.array(_vec3("staircase direction", self.direction))
        n = float(np.linalg.norm(d))
        if n == 0.0:
            raise ConfigError("staircase direction must not be zero", field="direction")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / n))
        if not (self.period > 0 and math.isfinite(self.initial) and math.isfinite(self.increment)):
            raise ConfigError(f"staircase period must be > 0, got {self.period}", field="period")

    def magnitude(self, t: float) -> float:
        """Force magnitude at device time ``t`` [N] (0 outside [start, stop))."""
        if t < self.start or t >= self.stop:
            return 0.0
        return self.initial + self.increment * math.floor((t - self.start) / self.period)


@dataclass(frozen=True)
class PushSchedule:
    """All pushes of one run; their forces add up."""

    pushes: tuple[Push, ...] = ()
    """Constant pushes/impulses."""
    staircase: Staircase | None = None
    """A growing force, or None."""

    @classmethod
    def paper(cls, start: float = 0.0, initial: float = 5.0, increment: float = 3.0,
              period: float = 3.0) -> PushSchedule:
        """The paper's push: 5 N along -x from ``start`` [s], +3 N every 3 s."""
        return cls(staircase=Staircase(start, initial, increment, period, (-1.0, 0.0, 0.0)))

    @classmethod
    def impulse(cls, start: float, force: tuple[float, float, float],
                duration: float = 0.1) -> PushSchedule:
        """A single push of ``force`` [N] for ``duration`` [s] from ``start`` [s]."""
        return cls(pushes=(Push(start, duration, force),))

    def active(self, t: float) -> PushSchedule:
        """This schedule without the pushes that ended before device time ``t`` [s] (pushes
        expire: a schedule fed pushes one by one stays as long as the ones still due)."""
        kept = tuple(p for p in self.pushes if p.start + p.duration > t)
        return self if len(kept) == len(self.pushes) else PushSchedule(kept, self.staircase)

    def force(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """(3,) total force at device time ``t`` [N], world frame (fills ``out`` if given)."""
        f = np.zeros(3) if out is None else out
        f[:] = 0.0
        for p in self.pushes:
            if p.start <= t < p.start + p.duration:
                f += p.force
        if self.staircase is not None:
            mag = self.staircase.magnitude(t)
            if mag != 0.0:
                f += mag * np.asarray(self.staircase.direction)
        return f
