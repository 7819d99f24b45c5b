"""Collection walks for the data-driven model (paper, section III-A).

The nominal gait is walked at several step lengths (paper: 0.10-0.15 m), one episode per step
length. Each episode records, at the 1 kHz control rate, the CoP inputs ``mu`` (R^4: relative
to the left and to the right foot) and the CoM outputs ``eta`` (R^6: relative to both feet),
the redundant representation of section III-A, with the stance, the phase and the step index.
Episodes are :mod:`sim.dataset` recordings (kind ``"collection"``), so the 1 kHz data is kept
and :func:`resample` puts it on any dt grid later (``ddpc tune`` searches over dt).

Resampling is point sampling on the dt grid (every k-th tick, k = dt / tick), the same
as the online sampler sees; the start of a walk (initial double support and the first, half
step, ``skip_steps``) is dropped because it is not part of the periodic gait.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from core.errors import CollectionFell, ConfigError, DataError
from sim.dataset import Dataset, DatasetMeta, TickRecorder
from sim.excitation import DEFAULT_EXCITATION, Excitation
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.model import ExoModel, build_model
from sim.plant import PlantOptions
from sim.profile import PAYLOAD_BODIES, Payload, UserProfile
from sim.randomize import ModelRandomization
from sim.walk_session import SessionConfig, walk_session

COLLECTION_KIND = "collection"
"""``DatasetMeta.kind`` of collection episodes."""

FIELDS: dict[str, tuple[int, ...]] = {
    "t": (),
    "stance": (),
    "phase": (),
    "step_index": (),
    "walking": (),
    "mu": (4,),
    "eta": (6,),
}
"""Per-tick arrays of a collection episode and their shapes."""
EXCITATION_FIELD = {"excitation": (2,)}
"""The extra array of an episode walked with a CoM-target excitation: the offset applied
at each tick, stance frame xy [m] (the iv predictor's instrument)."""


@dataclass(frozen=True)
class CollectConfig:
    """What a collection run walks."""

    step_lengths: tuple[float, ...] = (0.10, 0.12, 0.15)
    """Step length of each episode [m]."""
    step_duration: float = 1.0
    """Step duration [s]."""
    episode_duration: float = 14.0
    """Device time of each episode from the start command [s]."""
    excitation: Excitation = DEFAULT_EXCITATION
    """CoM-target perturbation and step-length variation added to the walks (default
    :data:`sim.excitation.DEFAULT_EXCITATION`; :data:`sim.excitation.NO_EXCITATION`: the
    plain nominal gait) [-]."""

    def __post_init__(self) -> None:
        lengths = tuple(float(x) for x in self.step_lengths)
        if not lengths:
            raise ConfigError("CollectConfig.step_lengths is empty: give at least one [m]")
        bad = [x for x in lengths if not 0.02 <= x <= 0.25]
        if bad:
            raise ConfigError(f"step lengths {bad} m are outside 0.02-0.25 m",
                              field="step_lengths")
        if not 0.5 <= self.step_duration <= 2.0:
            raise ConfigError(f"step_duration {self.step_duration} s is outside 0.5-2 s",
                              field="step_duration")
        if not self.episode_duration >= 4.0 * self.step_duration:
            raise ConfigError(
                f"episode_duration {self.episode_duration} s is too short: walk at least "
                f"4 steps ({4 * self.step_duration} s)", field="episode_duration")
        object.__setattr__(self, "step_lengths", lengths)


@dataclass(frozen=True)
class Episode:
    """One collection walk: its 1 kHz arrays and metadata (ready for ``write_dataset``)."""

    arrays: dict[str, np.ndarray]
    """Per-tick arrays, see :data:`FIELDS`."""
    meta: DatasetMeta
    """Its metadata (kind "collection", gait, profile, seed)."""


@dataclass(frozen=True)
class Samples:
    """Collection data on the dt grid."""

    u: np.ndarray
    """(n, 4) CoP relative to the left and right foot, mu [m]."""
    y: np.ndarray
    """(n, 6) CoM relative to the left and right foot, eta [m]."""
    t: np.ndarray
    """(n,) device time of each sample [s]."""
    stance: np.ndarray
    """(n,) stance foot of each sample (LEFT/RIGHT) [-]."""
    dt: float
    """Spacing of the samples [s]."""
    source: str = ""
    """Where the data came from (a file name) [-]."""
    w: np.ndarray | None = None
    """(n, 4) instrument signal of the iv predictor, or None: the collection's CoM-target
    excitation (stance frame xy) and the foot offset p_R - p_L (= mu_L - mu_R), the
    exogenous signals that move the CoP [m]."""

    @property
    def n(self) -> int:
        """Number of samples [-]."""
        return int(self.u.shape[0])

    def slice(self, start: int, stop: int) -> Samples:
        """The samples [start, stop) (views)."""
        s = slice(start, stop)
        w = None if self.w is None else self.w[s]
        return replace(self, u=self.u[s], y=self.y[s], t=self.t[s], stance=self.stance[s], w=w)


def parse_payload(text: str) -> Payload:
    """A payload from ``NAME:MASS:BODY[:X,Y,Z]`` (mass [kg], offset [m] in the body frame).

    Raises:
        ConfigError: Malformed text, unknown body or out-of-range numbers.
    """
    parts = text.split(":")
    if len(parts) not in (3, 4):
        raise ConfigError(f"payload {text!r} must read NAME:MASS:BODY[:X,Y,Z], "
                          "e.g. load20:20:pelvis:0.05,0,0.10")
    name, mass_s, body = parts[:3]
    try:
        mass = float(mass_s)
        offset = tuple(float(v) for v in parts[3].split(",")) if len(parts) == 4 else (0, 0, 0)
    except ValueError:
        raise ConfigError(f"payload {text!r}: mass and offset must be numbers") from None
    if body not in PAYLOAD_BODIES:
        raise ConfigError(f"payload {text!r}: body {body!r} is not one of "
                          f"{', '.join(PAYLOAD_BODIES)}", field="body")
    if not 0.0 < mass <= 60.0 or len(offset) != 3 or max(map(abs, offset)) > 0.5:
        raise ConfigError(f"payload {text!r}: mass must be in (0, 60] kg and the offset 3 "
                          "values within 0.5 m", field="payload")
    return Payload(name, mass, body, offset)  # type: ignore[arg-type]


def with_payloads(profile: UserProfile, payloads: tuple[Payload, ...]) -> UserProfile:
    """The profile carrying ``payloads`` in addition to its own."""
    return replace(profile, payloads=(*profile.payloads, *payloads))


def collect_episode(
    profile: UserProfile,
    step_length: float,
    config: CollectConfig | None = None,
    randomization: ModelRandomization | None = None,
    plant_options: PlantOptions | None = None,
    controller_model: ExoModel | None = None,
    episode: int | None = None,
) -> Episode:
    """Walks the nominal gait at one step length and records mu/eta at 1 kHz.

    With ``config.excitation`` the CoM target carries its perturbation and the step length
    varies within the walk (:mod:`sim.excitation`), on the same controller.

    Args:
        profile: Who walks (payloads included).
        step_length: Step length of the walk [m].
        config: Step duration and episode length.
        randomization: Plant randomization (None: the nominal model).
        plant_options: Plant options (noise, delay...).
        episode: Index of the episode (seeds its excitation; default: the index of
            ``step_length`` in ``config.step_lengths``, else 0).
        controller_model: The model the low-level controller believes in. Default: the
            nominal model of ``profile`` (no randomization), the model every DDPC run's
            controller uses: G describes the closed loop *with* that controller, so a
            collection on a randomized plant must not hand the controller the plant's model.

    Returns:
        The episode (its metadata names the controller's model under
        ``extra["controller_model"]``; the excitation under ``extra["excitation"]``).

    Raises:
        CollectionFell: The walk fell (its data would not describe the gait).
    """
    cfg = config or CollectConfig()
    model = build_model(profile, randomization)
    nominal = controller_model if controller_model is not None else build_model(profile)
    exo = SimulatedExoskeleton(
        model, nominal, ExoConfig(step_length=step_length, duration=cfg.step_duration),
        plant_options,
    )
    exc = cfg.excitation
    if episode is None:
        episode = cfg.step_lengths.index(step_length) if step_length in cfg.step_lengths else 0
    exo.ctl.com_excitation = pert = exc.perturbation(episode)
    steps = exc.steps(step_length, episode)
    fields_ = FIELDS if pert is None else {**FIELDS, **EXCITATION_FIELD}
    rec = TickRecorder(fields_, capacity=round(cfg.episode_duration / exo.dt) + 2)
    extra_arrays = {} if pert is None else {"excitation": exo.ctl.excitation_offset}
    last_step = [0]

    def on_tick(s) -> None:
        rec.append(t=s.t, stance=s.stance, phase=s.phase, step_index=s.step_index,
                   walking=s.mode == "walking", mu=s.mu, eta=s.eta, **extra_arrays)
        if steps is not None and s.step_index != last_step[0] and s.mode == "walking":
            last_step[0] = s.step_index
            new = steps.at(s.step_index)
            if new is not None:
                exo.command("set_step_length", value=new)

    metrics = walk_session(exo, SessionConfig(duration=cfg.episode_duration), on_tick=on_tick)
    if metrics.fell:
        raise CollectionFell(
            f"the collection walk at step length {step_length:g} m fell after "
            f"{metrics.time_walked:.2f} s; its data would not describe the gait: use shorter "
            "steps or check the profile", step_length=step_length, time=metrics.time_walked)
    gait = {"step_length": step_length, "step_duration": cfg.step_duration,
            "episode_duration": cfg.episode_duration}
    meta = DatasetMeta.for_profile(
        profile, randomization, gait=gait, kind=COLLECTION_KIND, dt=exo.dt,
        extra={"metrics": metrics.as_dict(), "controller_model": model_summary(nominal),
               "excitation": {**exc.as_dict(), "episode": episode},
               "plant": exo.plant_options.name},
    )
    return Episode(arrays={k: v.copy() for k, v in rec.arrays().items()}, meta=meta)


def collect(
    profile: UserProfile,
    config: CollectConfig | None = None,
    randomization: ModelRandomization | None = None,
    plant_options: PlantOptions | None = None,
    controller_model: ExoModel | None = None,
) -> list[Episode]:
    """One :func:`collect_episode` per step length of ``config`` (one controller model)."""
    cfg = config or CollectConfig()
    nominal = controller_model if controller_model is not None else build_model(profile)
    return [collect_episode(profile, L, cfg, randomization, plant_options, nominal)
            for L in cfg.step_lengths]


def model_summary(model: ExoModel) -> dict:
    """Which model a controller believed in, for episode metadata (JSON-ready)."""
    rnd = model.randomization
    return {"profile": model.profile.name, "payload_mass": model.profile.payload_mass,
            "seed": None if rnd is None else int(rnd.seed),
            "total_mass": round(float(model.total_mass), 9)}


@dataclass(frozen=True)
class ResampleSpec:
    """How 1 kHz ticks become dt-grid samples."""

    dt: float = 0.02
    """Sample spacing [s]; a whole multiple of the tick spacing."""
    skip_steps: int = 1
    """Drop ticks before this many stance switches (double support, half first step) [-]."""
    walking_only: bool = True
    """Keep only ticks in the walking mode (drops the closing steps) [-]."""
    cop_average: bool = True
    """CoP sample = mean over the k ticks ending at the sample tick, not the tick alone:
    the contact CoP jitters tick to tick, and point samples (noise in the regressor) shrink
    G's CoP-to-CoM gain to a third of the pendulum's (see ``ddpc fit``'s CoP authority) [-]."""


def ticks_per_sample(dt: float, tick_dt: float) -> int:
    """k = dt / tick_dt as an int, or a DataError naming both."""
    k = round(dt / tick_dt)
    if k < 1 or abs(k * tick_dt - dt) > 1e-9:
        raise DataError(f"dt={dt:g} s is not a whole multiple of the recording's tick "
                        f"{tick_dt:g} s; choose dt = k * {tick_dt:g}", dt=dt, tick=tick_dt)
    return k


def resample(data: Dataset, spec: ResampleSpec | None = None, source: str = "") -> Samples:
    """Puts a collection episode on the dt grid (see the module docstring).

    Raises:
        DataError: Not a collection episode, dt not a multiple of its tick, missing arrays,
            the kept ticks not contiguous, or fewer than two samples left.
    """
    spec = spec or ResampleSpec()
    meta, a = data.meta, data.arrays
    where = source or meta.profile
    if meta.kind != COLLECTION_KIND:
        raise DataError(f"{where} is a {meta.kind!r} recording, not a collection episode; "
                        "record one with `ddpc collect`", kind=meta.kind)
    missing = sorted(set(FIELDS) - set(a))
    if missing:
        raise DataError(f"{where} lacks the arrays {missing}; re-record it", missing=missing)
    k = ticks_per_sample(spec.dt, meta.dt)
    keep = a["step_index"] >= spec.skip_steps
    if spec.walking_only:
        keep &= a["walking"] > 0.5
    idx = np.flatnonzero(keep)
    if idx.size and idx[-1] - idx[0] + 1 != idx.size:
        raise DataError(f"{where}: the walking ticks are not contiguous (the walk stopped and "
                        "restarted); record one walk per episode")
    idx = idx[::k]
    if spec.cop_average:
        idx = idx[idx >= k - 1]
    if idx.size < 2:
        raise DataError(f"{where}: fewer than 2 samples at dt={spec.dt:g} s after dropping "
                        f"{spec.skip_steps} step(s); walk longer", samples=int(idx.size))
    if spec.cop_average:
        csum = np.vstack([np.zeros((1, a["mu"].shape[1])), np.cumsum(a["mu"], axis=0)])
        u = (csum[idx + 1] - csum[idx + 1 - k]) / k
    else:
        u = a["mu"][idx]
    w = None
    if "excitation" in a:  # collected with excitation: the instruments of the iv predictor
        w = np.hstack([a["excitation"][idx], u[:, 0:2] - u[:, 2:4]])
    return Samples(u=u, y=a["eta"][idx], t=a["t"][idx],
                   stance=a["stance"][idx].astype(int), dt=spec.dt, source=source, w=w)
