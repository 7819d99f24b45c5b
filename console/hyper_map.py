"""The console's flat view of :class:`core.hyper.Hyperparameters` and the way back.

The page edits a few named fields (T, T_ini, N, dt, Q and R diagonals, CoP margin, CoM
limits); :func:`apply_changes` maps them onto a new Hyperparameters, whose own validation
decides (ConfigError names the field and what to do). Nothing is changed on failure.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from console.backend import HyperValue
from core.errors import ConfigError
from core.hyper import Hyperparameters

FIELDS = {
    "T": "T",
    "T_ini": "t_ini",
    "N": "N",
    "dt": "dt",
    "Q": "Q",
    "R": "R",
    "cop_margin": "cop_margin",
    "com_lb": "com_lb",
    "com_ub": "com_ub",
}
"""Console field -> Hyperparameters attribute."""


def flat_hyper(h: Hyperparameters) -> dict[str, HyperValue]:
    """The console's fields of ``h`` (Q and R as their diagonals)."""
    out: dict[str, HyperValue] = {}
    for key, attr in FIELDS.items():
        v = getattr(h, attr)
        if key in ("Q", "R"):
            v = tuple(float(x) for x in np.diag(np.array(v)))
        elif isinstance(v, tuple):
            v = tuple(float(x) for x in v)
        out[key] = v
    return out


def apply_changes(h: Hyperparameters, changes: Mapping[str, HyperValue]) -> Hyperparameters:
    """A validated copy of ``h`` with the console's ``changes`` (raises ConfigError)."""
    unknown = sorted(set(changes) - set(FIELDS))
    if unknown:
        raise ConfigError(f"unknown hyperparameter(s) {unknown}; known: {sorted(FIELDS)}")
    kw = {}
    for key, value in changes.items():
        if key in ("Q", "R") and np.ndim(value) == 1:
            kept = np.array(getattr(h, FIELDS[key]))
            if len(value) == len(kept) and np.allclose(kept, np.diag(np.diag(kept))):
                value = tuple(value)  # a diagonal replaces a diagonal weight
        kw[FIELDS[key]] = value
    return h.replace(**kw)
