"""The flat, named view of :class:`core.hyper.Hyperparameters` and the way back: the fields
as the console's page shows them and as planner settings travel over the bridge.

The page edits a few named fields (T, T_ini, N, dt, Q and R diagonals, CoP margin, CoM
limits); :func:`apply_changes` maps them onto a new Hyperparameters, whose own validation
decides (ConfigError names the field as the page spells it and says what to do). Nothing is
changed on failure. :class:`Hyperparameters` is the only validator: the fake backend, the
planner process and the fit (``store.fitting.FitSpec.of``) all go through it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from core.errors import ConfigError
from core.hyper import Hyperparameters

HyperValue = float | int | str | tuple[float, ...]
"""One hyperparameter value: a scalar, a diagonal (tuple) or a name."""

ETA_NAMES = ("x rel. L", "y rel. L", "z rel. L", "x rel. R", "y rel. R", "z rel. R")
"""The CoM coordinates eta, in order [-]."""
MU_NAMES = ("x rel. L", "y rel. L", "x rel. R", "y rel. R")
"""The CoP coordinates mu, in order [-]."""


@dataclass(frozen=True)
class Field:
    """One hyperparameter as the page shows it."""

    key: str
    """Name on the page, in messages and on the wire (the paper's spelling)."""
    attr: str
    """The :class:`Hyperparameters` attribute it sets."""
    unit: str
    """Unit shown in brackets."""
    doc: str
    """What it is (the field's hint)."""
    parts: tuple[str, ...] = ()
    """Names of the entries of a vector field (a diagonal or a bound per coordinate)."""
    integer: bool = False
    """Whether the value is a whole number."""

    @property
    def label(self) -> str:
        """``"T_ini [samples]"``."""
        return f"{self.key} [{self.unit}]"

    def part_label(self, i: int) -> str:
        """Label of entry ``i`` of a vector field, e.g. ``"Q CoM x rel. L [1/m²]"``."""
        return f"{self.key} {self.parts[i]} [{self.unit}]"


FIELDS = (
    Field("T", "T", "samples", "data samples in the Hankel matrices", integer=True),
    Field("T_ini", "t_ini", "samples", "past window fixing the initial state", integer=True),
    Field("N", "N", "samples", "prediction horizon", integer=True),
    Field("dt", "dt", "s", "spacing of the data and plan samples (a multiple of 1 ms)"),
    Field("Q", "Q", "1/m²", "CoM tracking weight (diagonal)", ETA_NAMES),
    Field("R", "R", "1/m²", "CoP tracking weight (diagonal)", MU_NAMES),
    Field("cop_margin", "cop_margin", "m", "margin between the CoP and the sole edge"),
    Field("com_lb", "com_lb", "m", "lower CoM bound relative to each foot (-inf: none)", ETA_NAMES),
    Field("com_ub", "com_ub", "m", "upper CoM bound relative to each foot (inf: none)", ETA_NAMES),
)
"""The page's hyperparameter fields, in page order."""
BY_KEY = {f.key: f for f in FIELDS}
REFIT_KEYS = ("T", "T_ini", "N", "dt")
"""Fields G depends on: changing one needs a new G (fitted, shown, accepted)."""


def flat_hyper(h: Hyperparameters) -> dict[str, HyperValue]:
    """The console's fields of ``h`` (Q and R as their diagonals)."""
    out: dict[str, HyperValue] = {}
    for f in FIELDS:
        v = getattr(h, f.attr)
        if f.key in ("Q", "R"):
            v = tuple(float(x) for x in np.diag(np.array(v)))
        elif isinstance(v, tuple):
            v = tuple(float(x) for x in v)
        out[f.key] = v
    return out


def page_message(message: str) -> str:
    """A core message with each attribute spelled as the page spells its field."""
    for f in FIELDS:
        if f.attr != f.key:
            message = re.sub(rf"\b{re.escape(f.attr)}\b", f.key, message)
    return message


def apply_changes(h: Hyperparameters, changes: Mapping[str, HyperValue]) -> Hyperparameters:
    """A validated copy of ``h`` with the console's ``changes`` (raises ConfigError)."""
    unknown = sorted(set(changes) - set(BY_KEY))
    if unknown:
        raise ConfigError(f"unknown hyperparameter(s) {unknown}; known: {sorted(BY_KEY)}")
    kw = {}
    for key, value in changes.items():
        attr = BY_KEY[key].attr
        if key in ("Q", "R") and np.ndim(value) == 1:
            kept = np.array(getattr(h, attr))
            if len(value) == len(kept) and np.allclose(kept, np.diag(np.diag(kept))):
                value = tuple(value)  # a diagonal replaces a diagonal weight
        kw[attr] = value
    try:
        return h.replace(**kw)
    except ConfigError as exc:
        field = exc.diagnostics.get("field")
        key = next((f.key for f in FIELDS if f.attr == field), field)
        raise ConfigError(page_message(exc.message), **{**exc.diagnostics, "field": key}) from exc


def needs_new_g(old: Hyperparameters, new: Hyperparameters) -> bool:
    """Whether G fitted for ``old`` cannot serve ``new`` (T, T_ini, N or dt changed)."""
    return (old.T, old.t_ini, old.N, old.dt) != (new.T, new.t_ini, new.N, new.dt)


def hyper_digest(h: Hyperparameters) -> str:
    """A short digest of every hyperparameter of ``h`` (equal sets, equal digests)."""
    text = json.dumps(asdict(h), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]
