"""One experiment run: a closed-loop walk described by a JSON-able :class:`RunSpec`.

A run builds the plant (profile, payloads, randomized model or a fixed user CoM offset,
noise, delay, pushes), the exoskeleton with the controller on the *nominal* model of the
profile, the planner named by ``controller`` (see :mod:`experiments.controllers`), walks
``duration`` seconds and returns a flat dict: the spec, the walk metrics and the planner's
QP statistics. Runs are independent, so they are executed in worker processes.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from core import planners
from core.errors import ConfigError
from sim.collect import parse_payload, with_payloads
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.model import ExoModel, build_model
from sim.plant import PlantOptions, SensorNoise
from sim.plant_names import DEFAULT_PLANT
from sim.plant_presets import plant_options
from sim.profile import UserProfile, load_profile
from sim.push import Push, PushSchedule
from sim.randomize import ModelRandomization
from sim.walk_session import SessionConfig, walk_session


@dataclass(frozen=True)
class UserComOffset(ModelRandomization):
    """A deterministic mismatch: the user's HAT CoM moved by ``shift_x`` [m] (fore-aft).

    Reuses the randomization hook of :func:`sim.device.build_links` (no other segment
    changes; the masses stay the same).
    """

    shift_x: float = 0.0
    """Fore-aft shift of the user's HAT CoM in the torso frame [m]."""

    def perturbations(self) -> dict[str, tuple[np.ndarray, float]]:
        """Only the HAT moves; its inertia is unchanged."""
        return {"hat": (np.array([self.shift_x, 0.0, 0.0]), 1.0)}


@dataclass(frozen=True)
class RunSpec:
    """What one run walks with (every field JSON-able)."""

    run_id: str
    """Unique name of the run in its experiment (file stem of its raw JSON) [-]."""
    controller: str = "nominal"
    """A planner registry name (:func:`core.planners.names`: "nominal", "lip", "ddpc") [-]."""
    plant: str = DEFAULT_PLANT
    """"realistic" or "ideal" (:mod:`sim.plant_presets`) [-]."""
    profile: str = "default"
    """Profile name or TOML path [-]."""
    payloads: tuple[str, ...] = ()
    """Extra payloads on the plant, "NAME:KG:BODY[:X,Y,Z]" [-]."""
    model_seed: int | None = None
    """Randomized plant model (paper's 50 models), None: nominal [-]."""
    com_offset_x: float = 0.0
    """Fixed fore-aft shift of the user's HAT CoM in the plant [m]."""
    step_length: float = 0.15
    """Desired step length [m]."""
    step_duration: float = 1.0
    """Step duration [s]."""
    duration: float = 11.0
    """Run length from the start command [s]."""
    push_paper: bool = False
    """The paper's push: 5 N along -x from t=0, +3 N every 3 s [-]."""
    push_impulse: tuple[float, float, float] | None = None
    """One push (start [s], duration [s], force along x [N]) [-]."""
    noise: float = 0.0
    """Std of the CoM and CoP measurement noise [m]."""
    delay: float = 0.0
    """Measurement delay [s]."""
    g_file: str | None = None
    """G snapshot for "ddpc" (None: the planner collects on the fly) [-]."""
    online: bool = False
    """DDPC with the online update (first 5 s collected, T=250, G every 1.5 s) [-]."""
    controller_knows_payload: bool = False
    """Give the low-level controller a model with the extra payloads (default: it does not
    know them; on our simulator an unknown payload of a few kg already stops the start of
    the walk, see ``ddpc eval limits``) [-]."""
    tags: dict[str, Any] = field(default_factory=dict)
    """Experiment-specific labels for the tables (speed, axis, value...) [-]."""

    def __post_init__(self) -> None:
        if not planners.known(self.controller):  # a run can use any registered planner
            raise ConfigError(f"controller {self.controller!r} is not one of "
                              f"{planners.names()}", field="controller")  # fmt: skip
        if self.push_impulse is not None:
            object.__setattr__(self, "push_impulse", tuple(float(v) for v in self.push_impulse))
        object.__setattr__(self, "payloads", tuple(self.payloads))

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        d = asdict(self)
        d["payloads"] = list(self.payloads)
        d["push_impulse"] = None if self.push_impulse is None else list(self.push_impulse)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RunSpec:
        """Inverse of :meth:`as_dict`."""
        d = dict(d)
        d["payloads"] = tuple(d.get("payloads", ()))
        if d.get("push_impulse") is not None:
            d["push_impulse"] = tuple(d["push_impulse"])
        return cls(**d)

    def with_(self, **changes: Any) -> RunSpec:
        """A copy with changes."""
        return replace(self, **changes)


def plant_profile(spec: RunSpec) -> UserProfile:
    """The plant's profile: the named one plus the run's extra payloads."""
    return with_payloads(load_profile(spec.profile),
                         tuple(parse_payload(p) for p in spec.payloads))


def randomization_of(spec: RunSpec) -> ModelRandomization | None:
    """The plant's model change: a seed, a fixed CoM offset, or none."""
    if spec.model_seed is not None and spec.com_offset_x:
        raise ConfigError("a run takes either model_seed or com_offset_x, not both")
    if spec.model_seed is not None:
        return ModelRandomization(spec.model_seed)
    if spec.com_offset_x:
        return UserComOffset(seed=0, shift_x=spec.com_offset_x)
    return None


def plant_options_of(spec: RunSpec) -> PlantOptions:
    """The run's plant with its noise and delay."""
    noise = SensorNoise(com=spec.noise, cop=spec.noise) if spec.noise > 0 else SensorNoise()
    return plant_options(spec.plant, noise=noise, delay=spec.delay)


def pushes_of(spec: RunSpec) -> PushSchedule | None:
    """The run's pushes on the torso (None: none)."""
    if not spec.push_paper and spec.push_impulse is None:
        return None
    stair = PushSchedule.paper().staircase if spec.push_paper else None
    imp = () if spec.push_impulse is None else (
        Push(spec.push_impulse[0], spec.push_impulse[1], (spec.push_impulse[2], 0.0, 0.0)),)
    return PushSchedule(pushes=imp, staircase=stair)


def controller_model_of(spec: RunSpec) -> ExoModel:
    """The model a run's low-level controller believes in: the profile's nominal model.

    It has the profile's own payloads but not the run's extra ones (unless
    ``controller_knows_payload``): an extra payload is a mismatch, like a randomized model,
    which the controller never knows either. Collections for a run's G use the same model.
    """
    return build_model(plant_profile(spec) if spec.controller_knows_payload
                       else load_profile(spec.profile))


def build_exo(spec: RunSpec) -> SimulatedExoskeleton:
    """The exoskeleton of a run; its controller believes in :func:`controller_model_of`."""
    plant = build_model(plant_profile(spec), randomization_of(spec))
    return SimulatedExoskeleton(
        plant, controller_model=controller_model_of(spec),
        config=ExoConfig(step_length=spec.step_length, duration=spec.step_duration),
        plant_options=plant_options_of(spec), pushes=pushes_of(spec),
    )


def run_walk(spec: RunSpec) -> dict:
    """Executes one run; returns the spec, the walk metrics and the QP statistics.

    Raises:
        DdpcError: A bad spec, a missing G file, or a planner that cannot be built.
    """
    from experiments.controllers import make_controller

    t0 = time.perf_counter()
    exo = build_exo(spec)
    ctl = make_controller(spec, exo)
    observe = getattr(ctl.planner, "observe", None)  # DDPC averages the CoP over each dt
    metrics = walk_session(exo, SessionConfig(duration=spec.duration), ctl.planner, observe)
    return {**spec.as_dict(), **metrics.as_dict(), **ctl.stats(),
            "plan_clipped_fraction": exo.ctl.deviation.clipped_fraction,
            "run_duration": spec.duration, "wall_s": round(time.perf_counter() - t0, 3)}
