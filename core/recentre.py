"""Lateral re-centring of DDPC: a restoring term for the sideways drift of the planned CoM.

DDPC's plan reaches the joints through its CoM (the IK tracks the planned eta), and every plan
starts where the measured past says the CoM is: G fixes the first predicted samples from the
past, and the pull back to the reference that the CoP can give acts only later in the horizon
(a pendulum returns slowly at first). Replanned every 10 ms from the new measurement, the
executed part of each plan therefore has no restoring force: the lateral position walks. On
the default plant, nominal model, 0.15 m steps, the measured CoM went 4-6 cm sideways from the
reference (same side in both stances) within 5 steps, held there by the 5 cm safety clip,
where the nominal gait stays within 7 mm. Measured alternatives that did not bound it
(docs/coupling.md): a terminal weight of 20, a 1 cm soft CoM tube (the plan cannot satisfy it
from the measured start), an output-disturbance estimate from one-step prediction errors
(G predicts the next sample without bias, about 1 mm: the drift is not a prediction offset).

The re-centring estimates the slow lateral offset ``o`` of the measured CoM from the reference
(stance frame y, world-aligned axes; a first-order low-pass of time constant
``time_constant``, long enough to average the left/right sway) and hands the planner the
output offset ``-rate * period * o`` on the y components of both foot frames
(:meth:`core.ddpc.DDPCPlanner.step`, ``offset``): each plan, and so the CoM the IK tracks,
starts that much nearer the reference. Replanned every ``period`` this is a restoring rate
``rate`` [1/s] on the offset; with the low-pass the loop is second order, damping ratio
``1 / (2 sqrt(rate * time_constant))``.

Pure numerics: no simulator, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError

__all__ = ["DEFAULT_RECENTRING", "LateralRecentring", "RecentringSpec"]

_Y = (1, 4)
"""The lateral (y) components of eta in the left and right foot frames."""


@dataclass(frozen=True)
class RecentringSpec:
    """Settings of the lateral re-centring."""

    time_constant: float = 0.5
    """Low-pass time constant of the lateral offset estimate [s]."""
    rate: float = 20.0
    """Restoring rate on the estimated offset [1/s], as if each plan's start were executed
    exactly; the 80 ms plan filter and the replanning from the lagging measurement make the
    effective rate much lower (measured: 0.5 and 5 1/s still drifted 50 and 10-30 mm)."""
    limit: float = 0.05
    """Bound on the estimated offset [m] (the controller's plan deviation clip)."""

    def __post_init__(self) -> None:
        for name in ("time_constant", "rate", "limit"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"recentring {name} must be finite and > 0, got {v!r}",
                                  field=name)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio of the offset loop, 1 / (2 sqrt(rate * time_constant)) [-]."""
        return 1.0 / (2.0 * math.sqrt(self.rate * self.time_constant))


class LateralRecentring:
    """The running lateral offset estimate and the planner offset it gives.

    Args:
        spec: Time constant, rate, bound.
        dt: Spacing of the samples that :meth:`update` receives [s].
        period: Replanning period (the planner offset is applied once per plan) [s].
    """

    def __init__(self, spec: RecentringSpec, dt: float, period: float) -> None:
        if not (dt > 0 and period > 0):
            raise ConfigError(f"dt and period must be > 0 s, got {dt}, {period}")
        self.spec = spec
        self.alpha = dt / (spec.time_constant + dt)
        """Low-pass gain per sample [-]."""
        self.gain = spec.rate * period
        """Share of the offset removed per plan [-]."""
        self.offset = 0.0
        """Estimated lateral offset of the measured CoM from the reference [m]."""
        self.updates = 0
        """Samples taken [-]."""
        self._out = np.zeros(6)

    def reset(self) -> None:
        """Back to no offset."""
        self.offset = 0.0

    def update(self, error_y: float) -> float:
        """One sample of the lateral error (measured minus reference CoM y, stance frame) [m];
        returns the new estimate [m]."""
        if not math.isfinite(error_y):
            return self.offset
        o = self.offset + self.alpha * (error_y - self.offset)
        lim = self.spec.limit
        self.offset = min(max(o, -lim), lim)
        self.updates += 1
        return self.offset

    def planner_offset(self) -> np.ndarray:
        """(6,) output offset for :meth:`core.ddpc.DDPCPlanner.step`: ``-gain * offset`` on
        the y components of both foot frames [m] (a new array)."""
        out = self._out.copy()
        out[list(_Y)] = -self.gain * self.offset
        return out


DEFAULT_RECENTRING = RecentringSpec()
"""The re-centring every DDPC hook runs unless told otherwise. Rate and time constant were
picked from single 15-30 s walks on the default plant's *nominal* model (rates 0.5, 5, 20,
50 1/s; docs/coupling.md), then checked against no re-centring on tuning models 100-102
(``scripts/tune_ddpc.py``, docs/eval/ddpc_tuning.md)."""
