"""The plants a run can walk on, by name: ``ideal`` and ``realistic`` (the default).

* ``ideal``: the controller reads the simulator's state (ground truth) with the gains it
  was first tuned with; kept for tests and comparison (it gives the walks of before the
  realistic plant existed, bit for bit).
* ``realistic``: what a real exoskeleton has: the sensors of :mod:`sim.sensor_specs`
  (encoders, pelvis IMU, load-cell soles, each with its latency) read through the state
  estimator of :mod:`sim.estimator`, and the low-level gains tuned for it
  (:data:`REALISTIC_CONTROLLER`). The actuation and contact realism of
  :func:`sim.actuation_options.realistic_mechanics` (torque lag, torque-speed envelope, joint
  friction, hip flexibility, ground friction and softness) is one more set of fields of
  :class:`sim.plant_options.PlantOptions` (:func:`realistic_with_mechanics`), not yet in this
  preset: the controller is not yet tuned for it (docs/plant.md, "Not yet in the preset").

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
           "controller_for", "plant_options", "realistic_options", "realistic_with_mechanics"]

IDEAL_CONTROLLER = ControllerConfig(
    Lambda=50.0, K_D=150.0, torque_limit=400.0, switch_force=0.15, switch_min_phase=0.6,
    qdd_filter=0.01, plan_filter=0.08, plan_deviation_limit=0.05)
"""The low-level controller of the ideal plant: its first tuning, spelled out so that the
ideal plant keeps giving the walks of before whatever the defaults become."""
REALISTIC_CONTROLLER = ControllerConfig(
    Lambda=25.0, K_D=20.0, K_D_base=300.0, K_D_swing=(15.0, 60.0, 60.0, 40.0, 8.0, 5.0),
    touchdown_search=0.02, estimator=EstimatorConfig())
"""The low-level controller tuned for the realistic plant (on randomized models 100-149 and
the default profile only; see docs/plant.md)."""


def realistic_options(**changes) -> PlantOptions:
    """The realistic plant's options, with ``changes`` (e.g. ``delay=0.005``)."""
    return replace(PlantOptions(name="realistic", sensing=SensingConfig()), **changes)


def realistic_with_mechanics(**changes) -> PlantOptions:
    """The realistic plant plus the actuation and contact realism
    (:func:`sim.actuation_options.realistic_mechanics`), with ``changes``: not yet the
    ``realistic`` preset, because the low-level controller is not yet tuned for it (with 5 ms
    of added delay the tuning models slip and fall in the first steps; docs/plant.md)."""
    return replace(PlantOptions(name="realistic+mechanics", sensing=SensingConfig(),
                                **realistic_mechanics()), **changes)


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
