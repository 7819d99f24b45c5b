"""The planner registry: one :class:`Planner` protocol and one :func:`build` for every path.

``ddpc walk``, ``ddpc eval``, the planner node (``ddpc planner``) and the console all build
their planner with ``build(name, spec)`` and take the controller names from :func:`names`
(CLI choices, the plan schema's sources, the console's dropdown, plot colours). A planner is
added by one module that calls :func:`register` at import, named either in
:data:`BUILTIN_MODULES` or in ``$EXO_DDPC_PLANNERS`` (comma-separated module names, imported
by every process of the stack, so the device's schema accepts the plans the planner node
sends).

Pure numerics: the builders take a ready :class:`PlannerSpec` (the nominal gait's reference,
the hyperparameters, G); making the gait or loading G is the caller's job.
"""

from __future__ import annotations

import importlib
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from core.ddpc_hook import OnlineSpec
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.lip_mpc import LIPConfig
from core.model import DataDrivenModel
from core.planner_stats import PlannerStats
from core.reference import GaitReference
from core.types import ExoState, PlanSegment

PLUGINS_ENV = "EXO_DDPC_PLANNERS"
"""Environment variable naming extra planner modules (comma-separated) [-]."""

BUILTIN_MODULES: tuple[str, ...] = ()
"""Planner modules of this project imported with the registry (the built-in three are
defined below)."""

LIP_CONFIG = LIPConfig(eps_abs=1e-4, eps_rel=1e-4, max_iter=1000)
"""LIP-MPC of every path: the paper's z, dt, N; OSQP tolerances 1e-4 (0.1 mm) instead of
the default 1e-5 and at most 1000 iterations (a solve past that counts as a failure), so a
run's solver time stays bounded (1e-5 gave 30-900 ms solves on this machine)."""


class Planner(Protocol):
    """What every path runs at 100 Hz (``core.ddpc_hook.DdpcHook``, ``core.lip_hook.LipHook``).

    ``walk_session`` calls it with the latest state; the planner node wraps it as its backend
    (``bridge.planner_adapter.HookPlanner``).
    """

    source: str
    """The registry name of the planner (the plan's source on the wire) [-]."""
    stats: PlannerStats
    """What it measured (QP solve and cycle times, failures) [-]."""

    def __call__(self, s: ExoState) -> PlanSegment | None:
        """One planning cycle: a segment, or None (keep the last plan / the nominal gait)."""

    def observe(self, s: ExoState) -> None:
        """Every control tick."""

    def close(self) -> None:
        """Ends what runs in the background (waits for it)."""


class NominalPlanner:
    """No planning: the device tracks its own nominal gait (the paper's first baseline)."""

    source = "nominal"

    def __init__(self) -> None:
        self.stats = PlannerStats()

    def __call__(self, s: ExoState) -> PlanSegment | None:
        """Always None."""
        return None

    def observe(self, s: ExoState) -> None:
        """Keeps nothing."""

    def close(self) -> None:
        """Nothing runs in the background."""


@dataclass(frozen=True)
class PlannerSpec:
    """What a planner is built from (the fields a kind does not use are ignored)."""

    gait: GaitReference | None = None
    """The nominal gait's phase-indexed references (every kind that plans needs one) [-]."""
    hyper: Hyperparameters | None = None
    """Planner hyperparameters (DDPC; None: sized from ``model``, dt 0.02 s) [-]."""
    model: DataDrivenModel | None = None
    """The data-driven model G (DDPC without ``online``) [-]."""
    online: OnlineSpec | None = None
    """Learn G online instead (DDPC; paper V-A) [-]."""
    active_from_step: int | None = None
    """Plan from this many touchdowns on (before: the nominal gait; None: the planner's own
    default) [-]."""


@dataclass(frozen=True)
class PlannerKind:
    """One registered planner."""

    name: str
    """Registry name: CLI choice, plan source on the wire, console dropdown entry [-]."""
    make: Callable[[PlannerSpec], Planner]
    """Builds the planner from a spec (raises ConfigError naming what is missing) [-]."""
    summary: str
    """One line for help texts [-]."""
    colour: str = "tab:gray"
    """Matplotlib colour of its lines in the experiment figures [-]."""
    plans: bool = True
    """False for the nominal gait (walks run without a planner hook) [-]."""
    needs_model: bool = False
    """Needs a G (or the online update) [-]."""


_lock = threading.Lock()
_kinds: dict[str, PlannerKind] = {}
_plugins_loaded = False


def register(kind: PlannerKind) -> PlannerKind:
    """Adds ``kind`` (ConfigError if its name is taken or not a plain identifier)."""
    if not kind.name.isidentifier() or kind.name != kind.name.lower():
        raise ConfigError(f"planner name {kind.name!r} must be a lower-case identifier")
    with _lock:
        if kind.name in _kinds and _kinds[kind.name] is not kind:
            raise ConfigError(f"a planner named {kind.name!r} is already registered")
        _kinds[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Removes a registered planner (tests)."""
    with _lock:
        _kinds.pop(name, None)


def load_plugins(force: bool = False) -> None:
    """Imports :data:`BUILTIN_MODULES` and the modules of ``$EXO_DDPC_PLANNERS`` (once, or
    again with ``force``: after the variable changed).

    Raises:
        ConfigError: A module cannot be imported (named, with what to do).
    """
    global _plugins_loaded
    if _plugins_loaded and not force:
        return
    _plugins_loaded = True
    extra = [m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(",") if m.strip()]
    for module in (*BUILTIN_MODULES, *extra):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ConfigError(
                f"planner module {module!r} (from ${PLUGINS_ENV}) cannot be imported: {exc}; "
                f"fix the module or remove it from ${PLUGINS_ENV}"
            ) from exc


def names() -> tuple[str, ...]:
    """Every registered planner's name, in registration order."""
    load_plugins()
    with _lock:
        return tuple(_kinds)


def known(name: str) -> bool:
    """Whether ``name`` is registered (a dict lookup: the plan decoder's check at 100 Hz)."""
    if not _plugins_loaded:
        load_plugins()
    return name in _kinds


def kind(name: str) -> PlannerKind:
    """The planner registered as ``name`` (ConfigError naming the known ones)."""
    load_plugins()
    with _lock:
        found = _kinds.get(name)
    if found is None:
        raise ConfigError(f"unknown controller {name!r}; use one of {names()}", field="controller")
    return found


def build(name: str, spec: PlannerSpec) -> Planner:
    """The planner ``name`` built from ``spec``.

    Raises:
        ConfigError: Unknown name, or the spec lacks what the planner needs.
    """
    k = kind(name)
    if k.plans and spec.gait is None:
        raise ConfigError(f"the {name} planner needs the nominal gait's reference")
    return k.make(spec)


def colours() -> dict[str, str]:
    """Planner name -> figure colour."""
    return {n: kind(n).colour for n in names()}


def hyper_for(t_ini: int, N: int, dt: float, T: int) -> Hyperparameters:
    """The planner's hyperparameters for a G of these sizes (weights: the defaults)."""
    return Hyperparameters(T=T, t_ini=t_ini, N=N, dt=dt)


def _from_step(spec: PlannerSpec) -> dict:
    a = spec.active_from_step
    return {} if a is None else {"active_from_step": a}


def _lip(spec: PlannerSpec) -> Planner:
    from core.lip_hook import LipHook

    return LipHook(spec.gait, LIP_CONFIG, **_from_step(spec))


def _ddpc(spec: PlannerSpec) -> Planner:
    from core.ddpc_hook import DdpcHook

    if spec.online is not None:
        on = spec.online
        hp = spec.hyper or hyper_for(10, 20, 0.02, on.T)
        return DdpcHook(spec.gait, hp, None, on, **_from_step(spec))
    m = spec.model
    if m is None:
        raise ConfigError("the ddpc planner needs a data-driven model G or the online update")
    hp = spec.hyper or hyper_for(m.t_ini, m.horizon, 0.02, max(m.samples, 1))
    return DdpcHook(spec.gait, hp, m, **_from_step(spec))


register(PlannerKind("nominal", lambda spec: NominalPlanner(),
                     "no planner: the low-level controller tracks the nominal gait",
                     colour="tab:blue", plans=False))  # fmt: skip
register(PlannerKind("lip", _lip, "LIP-MPC baseline (z 0.8 m, dt 0.01 s, N 300)",
                     colour="tab:green"))  # fmt: skip
register(PlannerKind("ddpc", _ddpc, "data-driven predictive control on G",
                     colour="tab:orange", needs_model=True))  # fmt: skip
