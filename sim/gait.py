"""Walk plans: footholds, a ZMP reference on the stance soles and the CoM that tracks it.

How the nominal gait is made (the paper's comes from FROST; ours from a LIP/ZMP plan):

1. A *schedule* of segments: an initial double support that shifts the ZMP from between the
   feet onto the first stance sole, single-support steps (the first a half step, then full
   steps of length ``step_length``), a closing half step that lands beside the stance foot and
   a final double support back to the midpoint. Single support only: the stance switches
   instantly at touchdown.
2. The ZMP reference is piecewise constant on the stance sole centre (a smooth ramp in double
   support); Kajita's preview servo (:mod:`sim.zmp_preview`) gives the CoM at 1 ms at a
   constant height.
3. Each segment stores its CoM *relative to its own stance foothold*, sampled in the phase
   tau in [0, 1], so the controller can re-anchor at every touchdown and tolerate late or early
   landings (it indexes the plan by segment and phase, not by absolute time).

:mod:`sim.gait_library` turns the periodic middle step of such a plan into the paper's
7th-order Bezier :class:`core.reference.GaitReference`, checked through the whole-body IK.
Pure numerics: no files, no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from core.errors import ConfigError, DataError
from core.types import LEFT, RIGHT
from sim.zmp_preview import CoMPlan, PreviewConfig, plan_com

DOUBLE = "double"
SINGLE = "single"


@dataclass(frozen=True)
class GaitConfig:
    """Shape of the nominal walk."""

    step_length: float = 0.12
    """Forward distance between consecutive footholds [m] (0.05-0.25)."""
    duration: float = 1.0
    """Single-support step duration t_d [s]."""
    step_width: float = 0.2
    """Lateral distance between the sole centres [m]."""
    com_height: float = 0.85
    """Constant CoM height above the ground [m]."""
    swing_height: float = 0.045
    """Apex of the swing sole above the ground [m]."""
    landing_speed: float = 0.1
    """Downward speed of the swing sole at the end of the step [m/s]."""
    initial_double_support: float = 1.5
    """Double support before the first step, shifting the ZMP onto the stance sole [s]."""
    final_double_support: float = 1.5
    """Double support after the closing step, back to the midpoint [s]."""
    first_stance: int = LEFT
    """Stance foot of the first step (LEFT/RIGHT)."""
    preview_time: float = 1.6
    """Preview window of the ZMP servo [s]."""
    zmp_offset_x: float = 0.0
    """ZMP reference ahead (+) of the stance sole centre in single support [m]."""

    def __post_init__(self) -> None:
        checks = {
            "step_length": 0.0 <= self.step_length <= 0.3,
            "duration": 0.3 <= self.duration <= 3.0,
            "step_width": 0.05 <= self.step_width <= 0.6,
            "com_height": 0.3 <= self.com_height <= 1.5,
            "swing_height": 0.0 < self.swing_height <= 0.2,
            "landing_speed": 0.0 <= self.landing_speed <= 0.5,
            "initial_double_support": 0.2 <= self.initial_double_support <= 10.0,
            "final_double_support": 0.2 <= self.final_double_support <= 10.0,
            "preview_time": 0.2 <= self.preview_time <= 5.0,
            "zmp_offset_x": -0.1 <= self.zmp_offset_x <= 0.1,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(
                    f"GaitConfig.{name}={getattr(self, name)} is out of range; see its docstring",
                    field=name,
                )
        if self.first_stance not in (LEFT, RIGHT):
            raise ConfigError("GaitConfig.first_stance must be LEFT (0) or RIGHT (1)")


@dataclass(frozen=True)
class SegmentSpec:
    """One segment of a schedule, before the CoM is planned."""

    kind: str
    """DOUBLE or SINGLE."""
    stance: int
    """Stance foot (the reference frame of the segment's CoM)."""
    duration: float
    """Nominal duration [s]."""
    swing_target: np.ndarray
    """(2,) world xy where the other foot ends the segment [m]."""


@dataclass(frozen=True)
class Segment:
    """A planned segment: footholds and the CoM relative to the stance foothold."""

    kind: str
    """DOUBLE or SINGLE."""
    stance: int
    """Stance foot (LEFT/RIGHT)."""
    duration: float
    """Nominal duration [s]."""
    t0: float
    """Plan time at the start of the segment [s]."""
    stance_foot: np.ndarray
    """(2,) stance sole centre, plan world xy [m]."""
    swing_start: np.ndarray
    """(2,) other sole centre at the start, plan world xy [m]."""
    swing_target: np.ndarray
    """(2,) other sole centre at the end, plan world xy [m]."""
    com: np.ndarray
    """(K+1, 3) CoM relative to the stance sole centre at tau = k/K [m]."""
    com_vel: np.ndarray
    """(K+1, 3) CoM velocity [m/s]."""

    def com_at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """CoM relative to the stance sole and its velocity at phase ``tau`` (clamped)."""
        k_max = self.com.shape[0] - 1
        s = min(max(tau, 0.0), 1.0) * k_max
        i = min(int(s), k_max - 1)
        a = s - i
        return (
            (1.0 - a) * self.com[i] + a * self.com[i + 1],
            (1.0 - a) * self.com_vel[i] + a * self.com_vel[i + 1],
        )

    @cached_property
    def swing_offset(self) -> np.ndarray:
        """(2,) swing target relative to the stance foothold [m] (the paper's lambda)."""
        return self.swing_target - self.stance_foot


@dataclass(frozen=True)
class WalkPlan:
    """A whole walk: segments plus the world-frame CoM and ZMP it was planned with."""

    config: GaitConfig
    """The gait that produced it."""
    segments: tuple[Segment, ...]
    """Segments in order."""
    t: np.ndarray
    """(K,) plan time [s]."""
    com: np.ndarray
    """(K, 2) world CoM xy [m]."""
    zmp: np.ndarray
    """(K, 2) cart-table ZMP xy [m]."""
    zmp_ref: np.ndarray
    """(K, 2) ZMP reference xy [m]."""
    com_vel: np.ndarray = field(repr=False)
    """(K, 2) world CoM velocity [m/s]."""
    com_acc: np.ndarray = field(repr=False)
    """(K, 2) world CoM acceleration [m/s^2]."""

    def index(self, t: float) -> int:
        """The sample nearest plan time ``t`` [s], clamped to the plan."""
        dt = self.t[1] - self.t[0]
        return int(min(max(round((t - self.t[0]) / dt), 0), self.t.size - 1))

    def com_state(self, t: float) -> np.ndarray:
        """(2, 3) CoM position, velocity, acceleration per axis at plan time ``t`` (nearest
        sample, clamped) [m, m/s, m/s^2]: the initial state of a continuation plan."""
        k = self.index(t)
        return np.stack([self.com[k], self.com_vel[k], self.com_acc[k]], axis=1)

    @property
    def n_steps(self) -> int:
        """Number of single-support steps."""
        return sum(1 for s in self.segments if s.kind == SINGLE)


def walking_schedule(
    cfg: GaitConfig, feet: np.ndarray, n_steps: int, stance: int, start: bool = True
) -> list[SegmentSpec]:
    """Segments of a straight walk that ends standing with the feet side by side.

    Args:
        cfg: Gait settings.
        feet: (2, 2) world xy of the LEFT and RIGHT sole centres now [m].
        n_steps: Number of full-or-half single-support steps before the closing step (>= 1).
        stance: Stance foot of the first step.
        start: Begin with the initial double support (False when continuing a walk).
    """
    if n_steps < 1:
        raise DataError(f"a walk needs at least one step, got n_steps={n_steps}")
    feet = np.asarray(feet, dtype=float).copy()
    specs: list[SegmentSpec] = []
    if start:
        specs.append(
            SegmentSpec(DOUBLE, stance, cfg.initial_double_support, feet[1 - stance].copy())
        )
    first_half = start or abs(feet[0, 0] - feet[1, 0]) < 1e-3
    for k in range(n_steps):
        sw = 1 - stance
        advance = cfg.step_length * (0.5 if (k == 0 and first_half) else 1.0)
        target = np.array([feet[stance, 0] + advance, feet[sw, 1]])
        specs.append(SegmentSpec(SINGLE, stance, cfg.duration, target))
        feet[sw] = target
        stance = sw
    specs.extend(stopping_schedule(cfg, feet, stance))
    return specs


def stopping_schedule(cfg: GaitConfig, feet: np.ndarray, stance: int) -> list[SegmentSpec]:
    """The closing step (the swing foot lands beside the stance foot) and final double support."""
    sw = 1 - stance
    target = np.array([feet[stance, 0], feet[sw, 1]])
    return [
        SegmentSpec(SINGLE, stance, cfg.duration, target),
        SegmentSpec(DOUBLE, sw, cfg.final_double_support, np.array(feet[stance], float)),
    ]


def shift_weight(n: int) -> np.ndarray:
    """(n,) weight 0 -> 1 of a double support's ZMP shift over its n samples: a half cosine
    over 5-65 % of the segment [-]."""
    s = np.linspace(0.0, 1.0, n, endpoint=False)
    return 0.5 - 0.5 * np.cos(np.pi * np.clip((s - 0.05) / 0.6, 0.0, 1.0))


def _zmp_reference(
    specs, feet, dt: float, offset: float, start: np.ndarray | None
) -> tuple[np.ndarray, list[tuple]]:
    """ZMP reference (K, 2) and per-segment (start index, n, stance xy, other xy, target).

    ``start`` is where the ZMP begins (the standing CoM xy); default the feet midpoint.
    """
    feet = np.asarray(feet, dtype=float).copy()
    parts, meta, i0 = [], [], 0
    for spec in specs:
        n = round(spec.duration / dt)
        st, other = feet[spec.stance].copy(), feet[1 - spec.stance].copy()
        zmp_st = st + np.array([offset, 0.0])
        if spec.kind == SINGLE:
            parts.append(np.tile(zmp_st, (n, 1)))
        else:
            # Smooth shift from the midpoint (start) onto the stance sole, or back (end).
            w = shift_weight(n)
            mid = 0.5 * (st + other) + np.array([offset, 0.0])
            if i0 == 0:  # initial: from under the standing CoM onto the first stance sole
                a, b = (start if start is not None else mid), zmp_st
            else:  # final: from the last stance sole (now the other foot) to the midpoint
                a, b = other + np.array([offset, 0.0]), mid
            parts.append(a + w[:, None] * (b - a))
        meta.append((i0, n, st, other, np.asarray(spec.swing_target, float)))
        feet[1 - spec.stance] = spec.swing_target
        i0 += n
    return np.concatenate(parts), meta


def plan_walk(
    cfg: GaitConfig,
    specs: list[SegmentSpec],
    feet: np.ndarray,
    start_com: np.ndarray | None = None,
    com0: np.ndarray | None = None,
    t0: float = 0.0,
    dt: float = 1e-3,
) -> WalkPlan:
    """Plans the CoM of a schedule with the ZMP preview servo.

    Args:
        cfg: Gait settings (CoM height, preview, ZMP offset).
        specs: The schedule (see :func:`walking_schedule`).
        feet: (2, 2) world xy of the LEFT and RIGHT sole centres at the start [m].
        start_com: (3,) standing CoM (world) when starting at rest: the ZMP starts under it and
            the CoM height blends from its z to ``cfg.com_height`` over the first segment;
            default at rest on the feet midpoint at ``cfg.com_height``.
        com0: (2, 3) CoM position, velocity, acceleration per axis when continuing a walk
            (overrides ``start_com``'s rest state).
        t0: Plan time of the first sample [s].
        dt: Sample time [s].
    """
    if not specs:
        raise DataError("plan_walk needs at least one segment")
    start_xy = None if start_com is None else np.asarray(start_com, float)[:2]
    zref, meta = _zmp_reference(specs, feet, dt, cfg.zmp_offset_x, start_xy)
    pcfg = PreviewConfig(dt=dt, com_height=cfg.com_height, preview_time=cfg.preview_time)
    if com0 is None:
        # Starting at rest: lead in with the first ZMP held for one preview window, so that
        # the servo's anticipation does not start with a jerk (a ZMP spike) at t0.
        n_pad = round(cfg.preview_time / dt)
        padded = np.concatenate([np.tile(zref[:1], (n_pad, 1)), zref])
        axes = [_tail(plan_com(padded[:, a], pcfg), n_pad) for a in range(2)]
    else:
        axes = [plan_com(zref[:, a], pcfg, com0[a]) for a in range(2)]
    com = np.stack([ax.pos for ax in axes], axis=1)
    vel = np.stack([ax.vel for ax in axes], axis=1)
    segments = []
    for k, (spec, (i0, n, st, other, target)) in enumerate(zip(specs, meta, strict=True)):
        idx = np.minimum(np.arange(i0, i0 + n + 1), com.shape[0] - 1)
        rel = np.empty((n + 1, 3))
        rel[:, :2] = com[idx] - st
        rel[:, 2] = cfg.com_height
        v = np.zeros((n + 1, 3))
        v[:, :2] = vel[idx]
        if k == 0 and start_com is not None and com0 is None:
            start_rel = np.asarray(start_com, float) - _ground_point(st)
            _blend_start(rel, v, start_rel, cfg, spec.duration)
        segments.append(
            Segment(spec.kind, spec.stance, spec.duration, t0 + i0 * dt, st, other, target, rel, v)
        )
    t = t0 + dt * np.arange(com.shape[0])
    zmp = np.stack([ax.zmp for ax in axes], axis=1)
    acc = np.stack([ax.acc for ax in axes], axis=1)
    return WalkPlan(cfg, tuple(segments), t, com, zmp, zref, vel, acc)


def _ground_point(xy: np.ndarray) -> np.ndarray:
    """(3,) ground point under a foothold xy."""
    return np.array([xy[0], xy[1], 0.0])


def _blend_start(rel: np.ndarray, vel: np.ndarray, start: np.ndarray, cfg, duration: float):
    """Makes the first segment start at rest exactly at ``start`` (CoM rel. stance foot).

    The preview plan anticipates its ZMP shift, so at t0 it is already a few mm away and
    moving; a minimum-jerk blend over the first half of the segment removes that offset (xy)
    and lowers the CoM from the standing height to ``cfg.com_height`` over the whole segment.
    """
    n = rel.shape[0]
    s = np.linspace(0.0, 1.0, n)
    half = np.minimum(2.0 * s, 1.0)
    b_xy, db_xy = (np.array(a) for a in zip(*(blend_weight(x) for x in half), strict=True))
    db_xy = db_xy * 2.0 * (s < 0.5)
    dev = rel[:, :2] - start[:2]
    vel[:, :2] = b_xy[:, None] * vel[:, :2] + (db_xy / duration)[:, None] * dev
    rel[:, :2] = start[:2] + b_xy[:, None] * dev
    b, db = (np.array(a) for a in zip(*(blend_weight(x) for x in s), strict=True))
    dz = cfg.com_height - float(start[2])
    rel[:, 2] = float(start[2]) + b * dz
    vel[:, 2] = db * dz / duration


def _tail(plan: CoMPlan, n: int) -> CoMPlan:
    return CoMPlan(plan.pos[n:], plan.vel[n:], plan.acc[n:], plan.zmp[n:])


def swing_height(cfg: GaitConfig, tau: float) -> tuple[float, float]:
    """Swing sole height above ground and its time derivative at phase ``tau``.

    ``z = h 16 s^2 (1-s)^2 + v_land T (1-s) s^2`` lifts to the apex ``h`` and lands with the
    downward speed ``v_land`` so that the force-based switch fires (see NOTES).
    """
    s = min(max(tau, 0.0), 1.0)
    h, T, vl = cfg.swing_height, cfg.duration, cfg.landing_speed
    z = h * 16.0 * s * s * (1.0 - s) ** 2 + vl * T * (1.0 - s) * s * s
    dz_ds = h * 16.0 * (2 * s * (1 - s) ** 2 - 2 * s * s * (1 - s)) + vl * T * (2 * s - 3 * s * s)
    return z, dz_ds / T


def blend_weight(tau: float) -> tuple[float, float]:
    """Minimum-jerk weight beta(tau) in [0, 1] and d beta / d tau."""
    s = min(max(tau, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2
