"""Excitation of the collection walks: what makes G's data richer than three nominal gaits.

The collection walks run the same closed loop as every DDPC run (the low-level controller on
the nominal model, :mod:`sim.collect`); two excitations are added to it:

* a band-limited random perturbation of the CoM target (stance frame, x and y): a multisine of
  ``components`` sinusoids per axis with random phases, log-spaced over ``band``, scaled to an
  RMS of ``com_amplitude`` per axis (smooth, so its rate goes into the IK's velocity target);
* step lengths varied within a walk: every ``step_every`` touchdowns the next steps take a
  length drawn uniformly within +-``step_spread`` of the episode's step length.

The CoM-target perturbation is exogenous (it does not depend on the walk's noise), which
makes it the instrument of the iv predictor (:mod:`core.iv`); it is recorded per tick with
the episode. Settings are a frozen dataclass, read from an ``[excitation]`` TOML table.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import ConfigError

__all__ = ["DEFAULT_EXCITATION", "NO_EXCITATION", "ComPerturbation", "Excitation", "StepSchedule"]


@dataclass(frozen=True)
class Excitation:
    """Excitation settings of a collection walk (all zero: the plain nominal gait)."""

    com_amplitude: float = 0.0
    """RMS of the CoM-target perturbation on each axis (x, y in the stance frame) [m]."""
    band: tuple[float, float] = (0.2, 2.0)
    """Frequency band of the perturbation [Hz]."""
    components: int = 12
    """Sinusoids per axis [-]."""
    step_spread: float = 0.0
    """Half width of the uniform step-length variation around the episode's length [m]."""
    step_every: int = 2
    """Touchdowns between two step-length changes [-]."""
    seed: int = 0
    """Seed of the phases and step lengths (each episode adds its index) [-]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "band", tuple(float(b) for b in self.band))
        lo, hi = self.band
        if not 0.0 <= self.com_amplitude <= 0.02:
            raise ConfigError(f"excitation.com_amplitude {self.com_amplitude} m is outside "
                              "0-0.02 m (a few mm excite; centimetres change the gait)",
                              field="com_amplitude")
        if not 0.0 < lo < hi <= 20.0:
            raise ConfigError(f"excitation.band {self.band} Hz must satisfy 0 < low < high <= 20",
                              field="band")
        if not 1 <= self.components <= 200:
            raise ConfigError("excitation.components must be 1-200", field="components")
        if not 0.0 <= self.step_spread <= 0.05:
            raise ConfigError(f"excitation.step_spread {self.step_spread} m is outside "
                              "0-0.05 m", field="step_spread")
        if not self.step_every >= 1:
            raise ConfigError("excitation.step_every must be >= 1", field="step_every")

    @property
    def active(self) -> bool:
        """Whether anything is added to the nominal gait."""
        return self.com_amplitude > 0.0 or self.step_spread > 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON/TOML-ready dict."""
        d = asdict(self)
        d["band"] = list(self.band)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Excitation:
        """From a dict (an ``[excitation]`` TOML table); unknown keys are errors."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ConfigError(f"unknown excitation settings {bad}; known: {sorted(known)}")
        return cls(**d)

    @classmethod
    def from_toml(cls, path: str | Path) -> Excitation:
        """The ``[excitation]`` table of a TOML file (or the whole file when it has none)."""
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"cannot read excitation settings {path}: {exc}") from None
        return cls.from_dict(data.get("excitation", data))

    def perturbation(self, episode: int = 0) -> ComPerturbation | None:
        """The CoM-target perturbation of episode ``episode`` (None when off)."""
        if self.com_amplitude <= 0.0:
            return None
        return ComPerturbation(self, np.random.default_rng([self.seed, episode, 1]))

    def steps(self, step_length: float, episode: int = 0) -> StepSchedule | None:
        """The step-length schedule of an episode at ``step_length`` (None when off)."""
        if self.step_spread <= 0.0:
            return None
        return StepSchedule(step_length, self.step_spread, self.step_every,
                            np.random.default_rng([self.seed, episode, 2]))


NO_EXCITATION = Excitation()
"""Nothing added: the plain nominal gait (the class's own defaults)."""

DEFAULT_EXCITATION = Excitation(com_amplitude=0.002, step_spread=0.02)
"""The collection walks' default (every collection path: :class:`sim.collect.CollectConfig`,
:class:`experiments.gprep.GJob`, ``ddpc collect``): a 2 mm RMS CoM-target multisine and step
lengths varied by +-2 cm every 2 touchdowns. Chosen on tuning models 100-107 at 0.16 and
0.19 m/s by ``scripts/tune_ddpc.py`` (docs/eval/ddpc_tuning.md, the plant with the
mechanics): with the default ridge 1e-4, DDPC walked 16 of 16 with a mean |cop_x_mean| of
25.2 mm (no excitation 26.2 mm, the nominal gait 28.3 mm; ridge 1e-5 without excitation tied
at 25.2 mm). 3 mm (24.9 mm) was not taken: it made the nominal-model collection walk at
0.10 m fall on the ideal plant; 6 mm made 5 of 12 collection walks on models 100-103 fall."""


class ComPerturbation:
    """r(t), r'(t): the multisine CoM-target offset (x, y) [m, m/s] (see the module)."""

    def __init__(self, cfg: Excitation, rng: np.random.Generator) -> None:
        k = cfg.components
        self.freq = 2 * math.pi * np.geomspace(cfg.band[0], cfg.band[1], k)  # [rad/s]
        self.phase = rng.uniform(0.0, 2 * math.pi, (2, k))
        self.amp = cfg.com_amplitude * math.sqrt(2.0 / k)  # RMS com_amplitude per axis
        self.offset = np.zeros(2)
        """The last offset returned [m]."""
        self.rate = np.zeros(2)
        """Its rate [m/s]."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Offset and rate at device time ``t`` [s] (the same arrays, updated)."""
        arg = self.freq * t + self.phase  # (2, k)
        self.offset[:] = self.amp * np.sin(arg).sum(axis=1)
        self.rate[:] = self.amp * (self.freq * np.cos(arg)).sum(axis=1)
        return self.offset, self.rate


class StepSchedule:
    """Step lengths of one walk: the episode's length varied every few touchdowns."""

    def __init__(self, length: float, spread: float, every: int, rng: np.random.Generator):
        self.length, self.spread, self.every, self._rng = length, spread, every, rng

    def at(self, touchdowns: int) -> float | None:
        """The new step length after ``touchdowns`` touchdowns, or None (keep it) [m]."""
        if touchdowns < 1 or touchdowns % self.every:
            return None
        return float(self.length + self._rng.uniform(-self.spread, self.spread))
