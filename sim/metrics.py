"""Per-run walking metrics, accumulated tick by tick without storing the run.

* ``fell``: the fall detector latched.
* ``time_walked``: device time from the start command until the end of the run or the fall [s].
* ``steps``: stance switches (touchdowns) while walking.
* ``step_length_mean``: mean forward distance between consecutive footholds of the full steps
  (the first, half step and the closing step excluded) [m].
* ``cop_offset_mean``: mean distance of the total CoP from the stance sole centre over the
  single-support ticks [m].
* ``cop_x_mean``, ``cop_y_mean``: the same CoP's mean fore-aft offset (positive forward) and
  mean lateral offset (positive *outward*, away from the other foot, so that left and right
  stance add up instead of cancelling) from the stance sole centre, single support only [m].
  ``cop_offset_mean`` mixes both; the x part is what a planner moves toward the centre.
* ``tracking_error``: the paper's V-B error, the integral of ``||y_act - y_des||^2`` over the
  non-CoM, non-yaw task outputs (pelvis roll/pitch, swing sole xyz, swing roll/pitch) [m^2 s].
* ``real_time_factor``: simulated time over wall-clock time.
* ``drive_cut_longest``, ``drive_cut_joint``: the longest unbroken run, while walking, of one
  joint's drive cutting its command (its static torque limit or torque-speed envelope; the
  ideal plant's drives never cut) [s], and that joint's name ("" when none cut);
  ``drive_cut_fraction``: the share of the walking ticks in which some drive cut [-].

On the realistic plant (the controller reads estimates) the step lengths and the CoP offset
come from the plant's true state (:attr:`sim.exoskeleton.SimulatedExoskeleton.judged`); the
tracking error is the controller's own, from its outputs at the estimated state.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sim.device import joint_names
from sim.tasks import TRACKED


@dataclass(frozen=True)
class WalkMetrics:
    """Summary of one closed-loop run."""

    fell: bool
    """Whether the fall detector latched [-]."""
    time_walked: float
    """Device time spent walking before the end or the fall [s]."""
    steps: int
    """Touchdowns while walking [-]."""
    step_length_mean: float
    """Mean achieved step length of the full steps (NaN if none) [m]."""
    cop_offset_mean: float
    """Mean CoP distance from the stance sole centre in single support [m]."""
    cop_x_mean: float
    """Mean fore-aft CoP offset from the stance sole centre in single support, + forward [m]."""
    cop_y_mean: float
    """Mean lateral CoP offset from the stance sole centre in single support, + outward [m]."""
    tracking_error: float
    """Integral of the squared non-CoM, non-yaw output error [m^2 s, rad^2 s mixed]."""
    real_time_factor: float
    """Simulated seconds per wall-clock second [-]."""
    duration: float
    """Simulated time of the whole run [s]."""
    max_torque: float
    """Largest commanded joint torque magnitude [N m]."""
    drive_cut_longest: float = 0.0
    """Longest unbroken run of one drive cutting its command while walking [s]."""
    drive_cut_joint: str = ""
    """The joint of that run ("" when no drive cut) [-]."""
    drive_cut_fraction: float = 0.0
    """Share of the walking ticks in which some drive cut its command [-]."""

    def as_dict(self) -> dict:
        """Plain JSON-ready dict (NaN becomes None)."""
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in d.items()}


class MetricsRecorder:
    """Accumulates :class:`WalkMetrics` from the per-tick values of a run.

    Args:
        dt: Control period [s].
    """

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.fell = False
        self.time_walked = 0.0
        self.duration = 0.0
        self.steps = 0
        self._lengths: list[float] = []
        self._cop_sum = 0.0
        self._cop_x = 0.0
        self._cop_y = 0.0
        self._cop_n = 0
        self._err = 0.0
        self._max_tau = 0.0
        self._e = np.zeros(12)
        self._mask = np.zeros(12)
        self._mask[TRACKED] = 1.0
        self._drive_run = np.zeros(12, dtype=np.int64)
        self._drive_longest = np.zeros(12, dtype=np.int64)
        self._drive_ticks = 0
        self._walk_ticks = 0

    def tick(
        self,
        walking: bool,
        single_support: bool,
        cop_rel_stance: np.ndarray,
        y_act: np.ndarray,
        y_des: np.ndarray,
        tau: np.ndarray,
        stance: int = 0,
        drive_cut: np.ndarray | None = None,
    ) -> None:
        """Adds one tick.

        Args:
            walking: The device is in a walking mode (walking or stopping).
            single_support: The controller is in a single-support step.
            cop_rel_stance: (2,) total CoP relative to the stance sole centre [m].
            y_act: (12,) measured task outputs.
            y_des: (12,) desired task outputs.
            tau: (12,) commanded torques [N m].
            stance: Stance foot, LEFT (0, the +y side) or RIGHT (1): the outward sign of y.
            drive_cut: (12,) joints whose drive cut the command [-] (None: none cut).
        """
        self.duration += self.dt
        t = tau.tolist()
        self._max_tau = max(self._max_tau, max(t), -min(t))
        if not walking or self.fell:
            return
        self.time_walked += self.dt
        self._walk_ticks += 1
        if drive_cut is not None:
            self._count_drive_cuts(drive_cut)
        if single_support:
            x, y = cop_rel_stance.tolist()
            self._cop_sum += math.sqrt(x * x + y * y)
            self._cop_x += x
            self._cop_y += -y if stance else y
            self._cop_n += 1
            e = np.subtract(y_act, y_des, out=self._e)
            np.multiply(e, e, out=e)
            self._err += float(e @ self._mask) * self.dt

    def _count_drive_cuts(self, cut: np.ndarray) -> None:
        run = self._drive_run
        if cut.any():
            self._drive_ticks += 1
        elif not run.any():
            return
        np.add(run, cut, out=run)
        np.multiply(run, cut, out=run)  # a tick without a cut ends the run
        np.maximum(self._drive_longest, run, out=self._drive_longest)

    def touchdown(self, step_length: float, full_step: bool) -> None:
        """Records a touchdown.

        Args:
            step_length: Forward distance of the landed sole ahead of the stance sole [m].
            full_step: The plan meant a full step (not the first half step or the closing one).
        """
        if not self.fell:
            self.steps += 1
            if full_step:
                self._lengths.append(step_length)

    def fall(self) -> None:
        """Latches the fall."""
        self.fell = True

    def result(self, wall_time: float) -> WalkMetrics:
        """The metrics so far, with the run's wall-clock time [s]."""
        lengths = np.asarray(self._lengths)
        n = self._cop_n
        return WalkMetrics(
            fell=self.fell,
            time_walked=round(self.time_walked, 6),
            steps=self.steps,
            step_length_mean=float(lengths.mean()) if lengths.size else float("nan"),
            cop_offset_mean=self._cop_sum / n if n else float("nan"),
            cop_x_mean=self._cop_x / n if n else float("nan"),
            cop_y_mean=self._cop_y / n if n else float("nan"),
            tracking_error=self._err,
            real_time_factor=self.duration / wall_time if wall_time > 0 else float("inf"),
            duration=round(self.duration, 6),
            max_torque=self._max_tau,
            drive_cut_longest=round(float(self._drive_longest.max()) * self.dt, 6),
            drive_cut_joint=(joint_names()[int(self._drive_longest.argmax())]
                             if self._drive_longest.any() else ""),
            drive_cut_fraction=self._drive_ticks / self._walk_ticks if self._walk_ticks else 0.0,
        )
