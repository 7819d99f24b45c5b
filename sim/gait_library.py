"""The nominal gait library: the paper's 7th-order Bezier step for any (profile, length, duration).

How a gait is made (our stand-in for FROST):

1. :func:`gait_config_for` sizes the walk for the model: step width = distance between the
   standing sole centres; constant CoM height = standing CoM height minus ``COM_DROP`` scaled
   with the leg (with the CoM over the sole centre an upright pelvis needs bent knees; at the
   standing height the knees would straighten and the IK would go singular); the ZMP sits
   ``LEAN`` leg lengths ahead of the standing CoM. Both scale with the user's leg so that every
   user of the range walks in the same posture (the same knee bend and ankle dorsiflexion);
   at the default user's leg they are exactly the default's -0.035 m and -0.03 m.
2. A straight walk of several steps is planned with ZMP preview control (:mod:`sim.gait`),
   and its periodic middle step (left stance, from ``-lambda`` to ``+lambda``) is taken.
3. That step is run through the whole-body IK (:mod:`sim.ik`) at 201 phases: the IK must reach
   every target (residual below 1e-6 m) inside the joint limits with the knee bent; otherwise
   :class:`core.errors.ModelError` says the step is kinematically infeasible for this user.
4. The outputs *achieved* by the IK (CoM and swing sole relative to the stance sole, pelvis and
   swing-sole orientation) are fitted with 7th-order Bezier curves in tau: a
   :class:`core.reference.GaitReference`.

Generation takes a fraction of a second, so the cache is in memory only, keyed by the model's
MJCF file (content-addressed: same profile and randomization, same file), step length and
duration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.bezier import bezier_eval, bezier_fit
from core.errors import ConfigError, ModelError, SolverError
from core.reference import GaitReference
from core.types import LEFT
from sim.gait import SINGLE, GaitConfig, Segment, plan_walk, walking_schedule
from sim.ik import IKConfig, WholeBodyIK
from sim.tasks import TaskTargets, actual_outputs, desired_outputs, flatten, world_targets

COM_DROP = 0.035
"""CoM height below the standing CoM while walking, for the reference leg [m]."""
REFERENCE_LEG = 0.4288 + 0.4305
"""Thigh + shank of the default (1.75 m) user [m]: the leg the gait's lengths are set for."""
LEAN = 0.09725
"""ZMP reference ahead of the standing CoM, per metre of leg [-]: the device+user CoM sits
far back (standing CoM about 0.11 m behind the sole centres) and the walking posture leans
forward over the ZMP; a ZMP on the sole centre would need more ankle dorsiflexion than the
joint limits allow. For the default user the ZMP lands 0.03 m behind the sole centre
(rounded to 0.1 mm: exactly the default's former fixed offset); a 1.50 m / 40 kg user leans
2 cm less (ZMP 5 cm behind), a 1.90 m / 90 kg user 1 cm more (2 cm behind)."""
ZMP_OFFSET_X = -0.03
"""ZMP reference behind the sole centre of the default user [m] (what ``LEAN`` gives)."""
BEZIER_DEGREE = 7
"""Degree of the paper's gait polynomials [-]."""
KNEE_MIN = 0.1
"""Smallest knee flexion accepted along the gait [rad] (straight knees are singular)."""
N_SAMPLES = 201
"""Phases at which the step is solved and fitted [-]."""


@dataclass(frozen=True)
class NominalGait:
    """A generated gait: the walk settings, its Bezier reference and how well it fits."""

    config: GaitConfig
    """Walk settings (the controller's swing height, CoM height, ...)."""
    reference: GaitReference
    """The periodic left-stance step as Bezier curves."""
    joints: np.ndarray
    """(N_SAMPLES, 12) joint angles of the IK solution along the step [rad]."""
    fit_error: float
    """Largest Bezier fit error over the sampled outputs [m or rad]."""


def gait_config_for(model, step_length: float, duration: float = 1.0, **overrides) -> GaitConfig:
    """Gait settings sized for ``model`` (an :class:`sim.model.ExoModel`)."""
    pm = model.pin_model
    data = pm.createData()
    com = pin.centerOfMass(pm, data, model.q_stand)
    pin.framesForwardKinematics(pm, data, model.q_stand)
    p = [data.oMf[pm.getFrameId(s)].translation for s in model.sole_sites]
    leg = model.geometry.thigh + model.geometry.shank
    kw = {
        "step_length": step_length,
        "duration": duration,
        "step_width": float(abs(p[0][1] - p[1][1])),
        "com_height": float(com[2] - 0.5 * (p[0][2] + p[1][2])
                            - COM_DROP * (leg / REFERENCE_LEG)),
        "zmp_offset_x": zmp_offset(float(com[0] - 0.5 * (p[0][0] + p[1][0])), leg),
    }
    kw.update(overrides)
    return GaitConfig(**kw)


def zmp_offset(com_x: float, leg: float) -> float:
    """ZMP reference relative to the stance sole centre [m] for a standing CoM ``com_x``
    (relative to the sole centres) and a leg of ``leg`` [m]: ``LEAN`` legs ahead of the CoM,
    rounded to 0.1 mm."""
    return round(com_x + LEAN * leg, 4)


def periodic_step(cfg: GaitConfig) -> Segment:
    """The periodic left-stance step of a long straight walk (stance foot at the origin)."""
    w = cfg.step_width / 2
    feet = np.array([[0.0, w], [0.0, -w]])
    plan = plan_walk(cfg, walking_schedule(cfg, feet, 8, LEFT), feet)
    steps = [s for s in plan.segments if s.kind == SINGLE and s.stance == LEFT]
    return steps[2]  # the third left step: steady state, far from the start and the stop


def generate(model, step_length: float, duration: float = 1.0) -> NominalGait:
    """Generates the nominal gait for ``model`` (see the module docstring).

    Raises:
        ConfigError: step length or duration out of range.
        ModelError: the step is kinematically infeasible for this model.
    """
    if not 0.05 <= step_length <= 0.25:
        raise ConfigError(f"step length must lie in [0.05, 0.25] m, got {step_length}")
    cfg = gait_config_for(model, step_length, duration)
    seg = periodic_step(cfg)
    pm = model.pin_model
    ik_cfg = IKConfig(iterations=20, tolerance=1e-16, max_residual=1e-6, verify=True)
    ik = WholeBodyIK(pm, model.sole_sites, ik_cfg)
    ik.reset(model.q_stand)
    anchor = pin.SE3(np.eye(3), np.array([0.0, cfg.step_width / 2, 0.0]))
    swing0 = np.array([*(seg.swing_start - seg.stance_foot), 0.0])
    tgt = TaskTargets.empty()
    taus = np.linspace(0.0, 1.0, N_SAMPLES)
    outputs = np.empty((N_SAMPLES, 12))
    joints = np.empty((N_SAMPLES, 12))
    data = pm.createData()
    try:
        _approach(ik, model, anchor, seg, cfg, swing0, data)
    except SolverError as exc:
        raise ModelError(
            f"step length {step_length} m is kinematically infeasible for profile "
            f"'{model.profile.name}': the IK cannot reach its first pose ({exc.message})"
        ) from exc
    for i, tau in enumerate(taus):
        desired_outputs(tgt, seg, float(tau), cfg, swing0)
        M_sw, com_w, R_pelvis = world_targets(anchor, tgt.y)
        try:
            res = ik.solve(LEFT, anchor, M_sw, com_w, R_pelvis)
        except SolverError as exc:
            raise ModelError(
                f"step length {step_length} m is kinematically infeasible for profile "
                f"'{model.profile.name}' at tau={tau:.2f}: {exc.message}",
                tau=float(tau),
            ) from exc
        joints[i] = res.q[7:]
        pin.framesForwardKinematics(pm, data, res.q)
        com = pin.centerOfMass(pm, data, res.q, False)
        M_sw_act = data.oMf[pm.getFrameId(model.sole_sites[1])]
        actual_outputs(outputs[i], flatten(anchor), com, data.oMi[1], M_sw_act)
    _check_joints(model, joints, step_length)
    return _fit(cfg, outputs, taus, joints, model.profile.name)


def _approach(ik: WholeBodyIK, model, anchor, seg, cfg, swing0, data, n: int = 50) -> None:
    """Walks the IK from the standing pose to the step's first pose (homotopy on targets)."""
    pm = model.pin_model
    pin.framesForwardKinematics(pm, data, model.q_stand)
    y0 = actual_outputs(
        np.empty(12),
        anchor,
        pin.centerOfMass(pm, data, model.q_stand, False),
        data.oMi[1],
        data.oMf[pm.getFrameId(model.sole_sites[1])],
    )
    y1 = desired_outputs(TaskTargets.empty(), seg, 0.0, cfg, swing0).y
    for s in np.linspace(0.0, 1.0, n):
        y = y0 + s * (y1 - y0)
        M_sw, com_w, R_pelvis = world_targets(anchor, y)
        ik.solve(LEFT, anchor, M_sw, com_w, R_pelvis)


def _check_joints(model, joints: np.ndarray, step_length: float) -> None:
    lo, hi = model.lower_limits, model.upper_limits
    bad = np.flatnonzero(((joints < lo) | (joints > hi)).any(axis=0))
    if bad.size:
        names = [model.joint_names[i] for i in bad]
        raise ModelError(
            f"step length {step_length} m needs joints {names} outside their limits",
            joints=names,
        )
    knee = [i for i, n in enumerate(model.joint_names) if n.endswith("knee")]
    if joints[:, knee].min() < KNEE_MIN:
        raise ModelError(
            f"step length {step_length} m straightens a knee (< {KNEE_MIN} rad): infeasible",
            knee_min=float(joints[:, knee].min()),
        )


def _fit(cfg: GaitConfig, y: np.ndarray, taus: np.ndarray, joints, name: str) -> NominalGait:
    alphas = {
        key: bezier_fit(taus, y[:, sl], BEZIER_DEGREE)
        for key, sl in (
            ("alpha_com", slice(0, 3)),
            ("alpha_pelvis", slice(3, 6)),
            ("alpha_swing", slice(6, 9)),
            ("alpha_swing_rot", slice(9, 12)),
        )
    }
    fitted = np.hstack(
        [
            bezier_eval(alphas[k], taus)
            for k in ("alpha_com", "alpha_pelvis", "alpha_swing", "alpha_swing_rot")
        ]
    )
    ref = GaitReference(
        step_length=cfg.step_length,
        step_width=cfg.step_width,
        duration=cfg.duration,
        com_height=cfg.com_height,
        name=f"{name}: ZMP preview + whole-body IK, Bezier {BEZIER_DEGREE}",
        **alphas,
    )
    return NominalGait(cfg, ref, joints, float(np.abs(fitted - y).max()))


_CACHE: dict[tuple[str, float, float], NominalGait] = {}


def nominal_gait(model, step_length: float, duration: float = 1.0) -> NominalGait:
    """The cached gait for (model, step length, duration); generated on first use."""
    key = (str(model.mjcf_path), round(float(step_length), 6), round(float(duration), 6))
    if key not in _CACHE:
        _CACHE[key] = generate(model, step_length, duration)
    return _CACHE[key]


def clear_cache() -> None:
    """Forgets every cached gait."""
    _CACHE.clear()
