"""Building the planner the console swaps in: nominal, LIP-MPC or DDPC for a profile.

The planners themselves live in ``core`` and their node adapters in ``bridge``; this module
only picks one, so the console never holds control math. A factory is
``(controller, hyper, model, profile, step_length) -> Planner`` (see :mod:`bridge.planner_switch`).

The nominal gait a LIP or DDPC planner follows is generated (the user model built in MuJoCo
and Pinocchio, the ZMP preview, the whole-body IK) in a worker *process*: in the planner's
own process those long C calls hold the GIL for up to 2 s on a loaded machine (measured),
which stopped the planner's heartbeat thread and latched PLANNER_LOST on the device. Each
(profile, step length) is generated once.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from bridge.planner_switch import Planner
from core.errors import ConfigError, DdpcError
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from core.reference import GaitReference
from sim.profile import UserProfile

PlannerFactory = Callable[
    [str, Hyperparameters, DataDrivenModel | None, UserProfile, float], Planner
]
"""(controller, hyperparameters, G or None, profile, step length [m]) -> planner."""

STEP_DURATION = 1.0
"""Step duration of the console's gaits [s] (the simulated device's)."""


def _make_gait(profile: UserProfile, step_length: float, duration: float) -> GaitReference:
    """In the worker process: the nominal gait's reference for ``profile``."""
    from sim.gait_library import nominal_gait
    from sim.model import build_model

    return nominal_gait(build_model(profile), step_length, duration).reference


class GaitWorker:
    """Nominal gait references made in one spawned worker process, cached by key."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._cache: dict[tuple, GaitReference] = {}

    def reference(self, profile: UserProfile, step_length: float) -> GaitReference:
        """The gait for ``profile`` at ``step_length`` [m] (ConfigError if it cannot be made)."""
        key = (profile, round(float(step_length), 6))
        with self._lock:
            if key not in self._cache:
                if self._pool is None:
                    ctx = multiprocessing.get_context("spawn")
                    self._pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
                future = self._pool.submit(_make_gait, profile, step_length, STEP_DURATION)
                try:
                    self._cache[key] = future.result()
                except DdpcError as exc:
                    raise ConfigError(f"no nominal gait for {profile.name}: {exc.message}") from exc
                except BrokenProcessPool as exc:
                    self._pool = None  # a fresh worker next time
                    raise ConfigError(f"the gait worker process died: {exc}") from exc
            return self._cache[key]

    def close(self) -> None:
        """Ends the worker process at once (a gait being made is dropped)."""
        pool, self._pool = self._pool, None  # no lock: a build may hold it for seconds
        if pool is not None:
            procs = list(getattr(pool, "_processes", {}).values())  # 3.11 has no terminate
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.kill()  # SIGKILL: gone without waiting to be scheduled on a busy machine


GAITS = GaitWorker()
"""The planner process's gait worker."""


def default_factory(
    controller: str,
    hyper: Hyperparameters,
    model: DataDrivenModel | None,
    profile: UserProfile,
    step_length: float,
) -> Planner:
    """A registered planner (:mod:`core.planners`) as a node backend, the gait made apart."""
    from bridge import planner_adapter
    from core import planners

    kind = planners.kind(controller)
    if kind.needs_model and model is None:
        raise ConfigError(f"{controller} needs an accepted G: collect data and rebuild G first")
    gait = GAITS.reference(profile, step_length) if kind.plans else None
    return planner_adapter.build_planner(
        controller, hyper=hyper, model=model, profile=profile, step_length=step_length,
        duration=STEP_DURATION, gait=gait,
    )  # fmt: skip
