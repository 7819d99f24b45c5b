"""How a planner's CoM plan reaches the IK (paper IV-C): interpolated, with its own acceleration.

A :class:`core.types.PlanSegment` holds the planned CoM at points dt apart. At each 1 kHz
tick the controller takes (paper: "CoM target positions and velocities for each control tick
is obtained via linear interpolation"):

* the position, linearly interpolated between the points;
* the velocity, linearly interpolated between the points' velocities (central differences,
  second-order one-sided at the ends), so it is continuous inside a plan;
* the acceleration, the slope of that velocity (piecewise constant).

Position and velocity go to the IK targets; the acceleration goes to the inverse-dynamics
feedforward through the IK Jacobian (``qdd = J^-1 [.., a_com, ..]``), instead of a difference
of joint velocities, whose spikes at each replan were what the former 80 ms low-pass was for.
The deviation from the nominal CoM keeps a per-axis bound as a safety clip only
(:class:`sim.tasks.DeviationFilter` counts how often it holds).

Pure numerics.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from core.types import PlanSegment

__all__ = ["PlanFollower", "interpolate"]


def interpolate(plan: PlanSegment, t: float, j: int) -> tuple[list[float], list[float],
                                                               list[float]]:
    """CoM xy of the plan's frame ``j`` (0: left, 3: right foot) at time ``t``.

    Args:
        plan: The segment (covering ``t``; outside it is clamped to its ends).
        t: Device time [s].
        j: Column of the x coordinate in eta (0 or 3).

    Returns:
        (position [m], velocity [m/s], acceleration [m/s^2]), 2 floats each, in the plan's
        (world-aligned foot) frame.
    """
    n, dt = plan.n, plan.dt
    s = (t - plan.t0) / dt
    if n < 2:
        x, y = plan.eta[0, j : j + 2].tolist()
        return [x, y], [0.0, 0.0], [0.0, 0.0]
    s = min(max(s, 0.0), n - 1.0)
    i = min(int(s), n - 2)
    a = s - i
    lo, hi = max(i - 2, 0), min(i + 4, n)
    pts = plan.eta[lo:hi, j : j + 2].tolist()  # points lo..hi-1
    k = i - lo  # index of point i in pts
    p0, p1 = pts[k], pts[k + 1]
    v0, v1 = _velocity(pts, k, i, n, dt), _velocity(pts, k + 1, i + 1, n, dt)
    b = 1.0 - a
    pos = [b * p0[0] + a * p1[0], b * p0[1] + a * p1[1]]
    vel = [b * v0[0] + a * v1[0], b * v0[1] + a * v1[1]]
    acc = [(v1[0] - v0[0]) / dt, (v1[1] - v0[1]) / dt]
    return pos, vel, acc


def _velocity(pts: list, k: int, i: int, n: int, dt: float) -> list[float]:
    """Velocity at point i (pts[k]): central difference; second-order one-sided at the
    segment's ends (exact for parabolas too)."""
    if 0 < i < n - 1:
        a, b = pts[k - 1], pts[k + 1]
        return [(b[0] - a[0]) / (2.0 * dt), (b[1] - a[1]) / (2.0 * dt)]
    if n < 3:
        a, b = pts[0], pts[1]
        return [(b[0] - a[0]) / dt, (b[1] - a[1]) / dt]
    s = 1.0 if i == 0 else -1.0  # second-order one-sided difference
    p0, p1, p2 = (pts[k], pts[k + 1], pts[k + 2]) if i == 0 else (pts[k], pts[k - 1], pts[k - 2])
    return [s * (-3.0 * p0[0] + 4.0 * p1[0] - p2[0]) / (2.0 * dt),
            s * (-3.0 * p0[1] + 4.0 * p1[1] - p2[1]) / (2.0 * dt)]


class PlanFollower:
    """The CoM xy target from a sequence of plans: each plan's interpolated trajectory, with
    the step between consecutive plans blended out.

    At a replan the target keeps its position and velocity: the difference between the old
    and the new plan now is added to an offset e that decays as a critically damped
    second-order system, ``e'' = -w^2 e - 2 w e'`` (``w = 1 / blend``); the first plan starts
    the same way from the target in force. The target is ``plan + e`` with rate
    ``plan' + e'`` and acceleration ``plan'' + e''``, all known: the feedforward needs no
    differencing. Only the plan-to-plan change is smoothed, not the plan (a low-pass on the
    whole deviation from the nominal delays every plan by its time constant).

    Args:
        blend: Time constant of the blend [s] (> 0).
        dt: Control period [s].
    """

    def __init__(self, blend: float, dt: float) -> None:
        self.w, self.dt = 1.0 / blend, dt
        self.e = np.zeros(2)
        """(2,) offset of the target from the current plan [m]."""
        self.e_dot = np.zeros(2)
        """(2,) its rate [m/s]."""
        self.pos = np.zeros(2)
        """(2,) the target [m]."""
        self.vel = np.zeros(2)
        """(2,) its rate [m/s]."""
        self.acc = np.zeros(2)
        """(2,) its acceleration [m/s^2]."""
        self.plan: object = None
        """The plan followed (None: none since :meth:`stop`)."""

    def follow(self, plan: object, sample: Callable, start: tuple | None = None) -> None:
        """One period on ``plan``: updates :attr:`pos`, :attr:`vel`, :attr:`acc`.

        Args:
            plan: The plan in force now.
            sample: ``sample(plan) -> (p, v, a)``: a plan's CoM xy, rate and acceleration now
                in the current stance frame (2 values each).
            start: (position, rate) of the target in force, when no plan was followed.
        """
        dt, w, e, ed = self.dt, self.w, self.e, self.e_dot
        p, v, a = sample(plan)
        if self.plan is None:  # the first plan: from the target in force
            e[:] = start[0]
            e -= p
            ed[:] = start[1]
            ed -= v
        elif plan is not self.plan:  # a replan: keep the target's position and rate
            po, vo, _ = sample(self.plan)
            e += po
            e -= p
            ed += vo
            ed -= v
        self.plan = plan
        edd = -w * w * e - 2.0 * w * ed
        ed += dt * edd
        e += dt * ed
        np.add(p, e, out=self.pos)
        np.add(v, ed, out=self.vel)
        np.add(a, edd, out=self.acc)

    def stop(self) -> None:
        """No plan any more: the next one starts from the target then in force."""
        self.plan = None
