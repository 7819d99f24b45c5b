"""Settings of the 1 kHz low-level controller (:mod:`sim.controller`) and its standing
posture segment."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.errors import ConfigError
from sim.estimator import EstimatorConfig
from sim.gait import DOUBLE, Segment
from sim.ik import IKConfig

REANCHOR_ITERATIONS = 4
"""Newton iterations on the tick after the stance frame was re-anchored (the targets jump by
the difference between the planned and the landed foot pose) [-]."""


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and thresholds of the low-level controller."""

    Lambda: float = 50.0
    """Passivity-based position-error rate Lambda [1/s]."""
    K_D: float = 150.0
    """Passivity-based damping K_D on every joint (and the base, unless ``K_D_base``)
    [N m s/rad]."""
    K_D_base: float | tuple[float, ...] | None = None
    """Damping K_D on the 6 base coordinates, one value or 6 (linear xyz, angular xyz in
    the pelvis frame) [N s/m, N m s/rad]; None: ``K_D``."""
    K_D_stance: tuple[float, float, float, float, float, float] | None = None
    """Damping K_D on a stance leg's hip yaw, roll, pitch, knee, ankle pitch and roll
    [N m s/rad]; None: ``K_D``."""
    K_D_swing: tuple[float, float, float, float, float, float] | None = None
    """Damping K_D on the swing leg's hip yaw, roll, pitch, knee, ankle pitch and roll
    (:mod:`sim.passivity` says why it differs from a stance leg's) [N m s/rad]; None:
    ``K_D``."""
    contact_moment_length: float = 0.0
    """Double support: 0 shares the base wrench between the soles by the static CoM ratio
    (the first law: each sole's CoP at the CoM's ground point); > 0 distributes it by
    weighted least norm, the soles' moments costing ``1 / length^2``
    (:func:`sim.passivity.distribute_wrench`) [m]."""
    zmp_split: bool = False
    """Double support with the static ratio (``contact_moment_length`` 0): split the base
    wrench at its ZMP instead (:meth:`sim.passivity.PassivityLaw._project_zmp`: the soles
    share the force by where the ZMP lies between them, each sole's CoP on the line through
    the ZMP across the feet) [-]. The ratio puts both soles' CoP at the ZMP, between the
    feet in a weight shift: the realistic plant's start asked the stance ankle roll for
    110-155 N m (its peak is 82), the sole rolled 0.3 rad onto its edge and yawed 0.28 rad
    (default profile, session 8)."""
    standing_moment_length: float = 0.05
    """Standing (no walk plan): :attr:`contact_moment_length` while the device stands [m];
    0: the static ratio. The ratio asks each sole for its share of the body's rolling moment
    about the CoM's ground point, 11 cm outside either sole when standing; with the realistic
    plant's soft gains (K_D 20) the soles rolled onto their edges over a long stand (default
    profile idle 30 s: ankle roll 0.33 rad, pelvis 55 mm sideways, CoM 35 mm off its target;
    user163_52kg idle 60 s then fell 1.5 s into the walk). 0.05 holds it within 1 mm, also
    with 5 ms of added delay (session 7). Walks keep :attr:`contact_moment_length`."""
    torque_limit: float = 400.0
    """Joint torque clip applied last [N m] (the plant may limit further)."""
    switch_force: float = 0.05
    """Swing-sole normal force that triggers the stance switch [fraction of body weight]:
    foot strike, as in the paper's guard (z_sw = 0, descending), well above the force
    sensors' noise. At 0.15 (the first value) the phase waited at 1 until the swing sole
    carried 15 % of the weight; the CoM target froze meanwhile and the stance sole rolled
    over its inner edge for 20-150 ms, longer the taller and heavier the user (1.90 m /
    90 kg fell at 4.2 s). Chosen on the default profile: tracking error 7.4e-4 -> 6.2e-6 at
    0.12 m steps, same step lengths (+0.1 mm)."""
    switch_min_phase: float = 0.6
    """Phase before which touchdown is ignored [-]."""
    touchdown_search: float = 0.0
    """While the phase waits at 1 for touchdown, the swing sole's target keeps descending at
    the gait's landing speed down to this depth below the ground [m]; 0: it waits at ground
    level (the first tuning). A sole that ends its step a millimetre high (a stance sole
    sunk into soft ground, a late or soft tracking) then still lands and loads, where
    waiting at ground level left it hovering and the device tipped over the inner edge."""
    qdd_filter: float = 0.01
    """Time constant of the low-pass on the differenced qd_d [s]."""
    plan_filter: float = 0.08
    """Time constant of the critically damped low-pass on a planner's CoM deviation from the
    nominal CoM (:class:`sim.tasks.DeviationFilter`) [s]; 0: the paper's coupling, the plan's
    interpolated position and velocity to the IK and its acceleration to the feedforward
    (:mod:`sim.plan_coupling`). The filter stays the default because it walked better with
    the DDPC planner as it is (docs/coupling.md, nominal model, 0.15 m steps, 25 s): direct
    coupling fell at 4.7-6.6 s with plans chained from the previous plan (the hook's
    default), and walked 25 s only with plans starting at the measured CoM
    (the hook's ``start_from = "measured"`` of then, since removed), then with a CoP 4.7 mm
    further back (cop_x_mean -20.5 vs -15.8 mm) and lateral plan deviations up to 21.5 mm
    per step (16.0 filtered)."""
    plan_blend: float = 0.03
    """With ``plan_filter`` 0: time constant of the blend from one plan into the next (and
    from the nominal into the first plan), :class:`sim.plan_coupling.PlanFollower` [s]."""
    plan_release: float = 0.08
    """With ``plan_filter`` 0: time constant of the critically damped return to the nominal
    CoM when no plan covers the device time any more (stale plans) [s]."""
    plan_deviation_limit: float = 0.05
    """Safety bound on each axis of the planner's CoM xy deviation from the nominal CoM that
    reaches the IK [m]: a plan never reaches the joints unchecked. 5 cm holds DDPC on the
    bound on 0-3 % of its planned ticks at 0.15 m steps (0-20 % at 0.10 and 0.19 m), so the
    planner, not the bound, sets the CoM; 2 cm (the first value) clipped 13-41 %."""
    dt: float = 1e-3
    """Control period [s]."""
    ik: IKConfig = field(default_factory=IKConfig)
    """Inverse-kinematics settings."""
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    """The state estimator's gains and filters (used on a plant with sensor models)."""

    def __post_init__(self) -> None:
        for name in ("Lambda", "K_D", "torque_limit", "switch_force", "plan_release", "plan_blend",
                     "plan_deviation_limit", "dt"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"ControllerConfig.{name} must be finite and > 0", field=name)
        if self.K_D_base is not None:
            kb = np.atleast_1d(np.asarray(self.K_D_base, float))
            if kb.shape not in ((1,), (6,)) or not (np.all(np.isfinite(kb)) and np.all(kb > 0)):
                raise ConfigError("ControllerConfig.K_D_base must be one or 6 finite values > 0",
                                  field="K_D_base")
        for name in ("K_D_stance", "K_D_swing"):
            value = getattr(self, name)
            if value is None:
                continue
            kd = np.asarray(value, float)
            if kd.shape != (6,) or not (np.all(np.isfinite(kd)) and np.all(kd > 0)):
                raise ConfigError(f"ControllerConfig.{name} must be 6 finite values > 0 "
                                  "(hip yaw, roll, pitch, knee, ankle pitch, roll)", field=name)
        if not 0.0 <= self.switch_min_phase < 1.0:
            raise ConfigError("ControllerConfig.switch_min_phase must lie in [0, 1)")
        if not (np.isfinite(self.plan_filter) and self.plan_filter >= 0):
            raise ConfigError("ControllerConfig.plan_filter must be >= 0 s (0: no filter)",
                              field="plan_filter")
        if not (np.isfinite(self.touchdown_search) and 0.0 <= self.touchdown_search <= 0.05):
            raise ConfigError("ControllerConfig.touchdown_search must lie in [0, 0.05] m",
                              field="touchdown_search")
        for name in ("contact_moment_length", "standing_moment_length"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"ControllerConfig.{name} must be >= 0 m", field=name)
        if self.qdd_filter < 0:
            raise ConfigError("ControllerConfig.qdd_filter must be >= 0 s")


def standing_segment(stance: int, com_rel: np.ndarray) -> Segment:
    """A double-support segment that holds the CoM at ``com_rel`` (stance frame) forever."""
    com = np.tile(np.asarray(com_rel, dtype=float), (2, 1))
    z2 = np.zeros(2)
    return Segment(DOUBLE, stance, np.inf, 0.0, z2, z2, z2, com, np.zeros((2, 3)))
