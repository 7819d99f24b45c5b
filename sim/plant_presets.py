"""The plants a run can walk on, by name: ``ideal`` and ``realistic`` (the default).

* ``ideal``: the controller reads the simulator's state (ground truth) with the gains it
  was first tuned with; kept for tests and comparison (it gives the walks of before the
  realistic plant existed, bit for bit).
* ``realistic``: what a real exoskeleton has: the sensors of :mod:`sim.sensor_specs`
  (encoders, pelvis IMU, load-cell soles, each with its latency) read through the state
  estimator of :mod:`sim.estimator`, the actuation and contact realism of
  :func:`sim.actuation_options.realistic_mechanics` (torque lag, torque-speed envelope, joint
  friction, hip flexibility, ground friction and softness), and the low-level gains tuned
  for it (:data:`REALISTIC_CONTROLLER`). :func:`realistic_sensing_only` keeps the sensing
  without the mechanics (the realistic preset of before, for comparison).

Every figure and its source is in the docstrings of the configuration fields and in
``docs/plant.md``.
"""

from __future__ import annotations

from dataclasses import replace

from core.errors import ConfigError
from sim.actuation_options import realistic_mechanics
from sim.controller_config import ControllerConfig
from sim.estimator import EstimatorConfig
from sim.plant_names import DEFAULT_PLANT, PLANTS
from sim.plant_options import PlantOptions
from sim.sensor_specs import SensingConfig

__all__ = ["DEFAULT_PLANT", "IDEAL_CONTROLLER", "PLANTS", "REALISTIC_CONTROLLER",
           "controller_for", "plant_options", "realistic_options", "realistic_sensing_only",
           "realistic_with_mechanics"]

IDEAL_CONTROLLER = ControllerConfig(
    Lambda=50.0, K_D=150.0, torque_limit=400.0, switch_force=0.15, switch_min_phase=0.6,
    qdd_filter=0.01, plan_filter=0.08, plan_deviation_limit=0.05)
"""The low-level controller of the ideal plant: its first tuning, spelled out so that the
ideal plant keeps giving the walks of before whatever the defaults become."""
REALISTIC_CONTROLLER = ControllerConfig(
    Lambda=25.0, K_D=20.0, K_D_base=(300.0, 300.0, 300.0, 300.0, 300.0, 100.0),
    K_D_swing=(15.0, 60.0, 60.0, 40.0, 8.0, 5.0), touchdown_search=0.02, zmp_split=True,
    estimator=EstimatorConfig())
"""The low-level controller tuned for the realistic plant (on randomized models 100-149 and
the default profile only; see docs/plant.md). The base yaw damping is 100 N m s/rad, the
other base axes 300: at 300 on the yaw, the stance hip yaw sat on its 200 N m clip in a
25 Hz yaw oscillation with 5 ms of added delay (tuning model 102 fell at 1.5 s even without
the mechanics; with them models 100-102 fell within 4 s), at 100 models 100-149 walk 11 s at
0.10 and 0.15 m with the mechanics and 5 ms (docs/plant.md). The double support splits the
base wrench at its ZMP (session 8): with the static ratio every start rolled the stance sole
0.3 rad onto its edge (tuning models 100-107 at 0.12 m: 0.314-0.321 rad; with the split
0.002-0.041) and turned the device by 1.6-4.9 deg in 7 s (with it 0.5-0.9); falls with 5 ms
on models 100-149 at 0.10/0.15 m: 9 of 100 walks either way, none without the delay
(models 100-119)."""


def realistic_options(**changes) -> PlantOptions:
    """The realistic plant's options (sensing, actuation and contact), with ``changes``
    (e.g. ``delay=0.005``)."""
    return replace(PlantOptions(name="realistic", sensing=SensingConfig(),
                                **realistic_mechanics()), **changes)


def realistic_with_mechanics(**changes) -> PlantOptions:
    """:func:`realistic_options` (the name of before, when the mechanics were not yet in
    the preset)."""
    return realistic_options(**changes)


def realistic_sensing_only(**changes) -> PlantOptions:
    """The device's sensing and estimator with ideal actuators and the stiff, friction-1.0
    contact: the realistic preset before the mechanics went in (comparison only)."""
    return replace(PlantOptions(name="realistic-sensing", sensing=SensingConfig()), **changes)


def plant_options(name: str, **changes) -> PlantOptions:
    """The options of the plant called ``name`` (one of :data:`PLANTS`), with ``changes``.

    Raises:
        ConfigError: an unknown plant name.
    """
    if name == "realistic":
        return realistic_options(**changes)
    if name == "ideal":
        return replace(PlantOptions(), **changes)
    raise ConfigError(f"unknown plant {name!r}: choose one of {', '.join(PLANTS)}",
                      field="plant")


def controller_for(options: PlantOptions) -> ControllerConfig:
    """The low-level controller tuned for a plant (by its preset name)."""
    return REALISTIC_CONTROLLER if options.name.startswith("realistic") else IDEAL_CONTROLLER
