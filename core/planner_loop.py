"""The 100 Hz planning cycle: latest state + gait reference + hyperparameters -> PlanSegment.

:class:`Planner` runs one of three modes behind one interface:

* ``"ddpc"``: samples (mu, eta) on the dt grid (:class:`core.sampler.GridSampler`, fed by
  :meth:`Planner.observe` at every control tick), builds the paper's references at the plan's
  sample times t_last + (1..N) dt, keeps the CoP in the stance sole box (both frames) and
  solves the DDPC QP.
* ``"lip"``: the LIP-MPC baseline from the CoM relative to the stance foot and a low-passed
  CoM velocity, on the same references.
* ``"nominal"``: the nominal gait as a segment (no QP).

A failed QP returns no segment (the device keeps its last plan and falls back on its own
nominal gait when that runs out) and is counted. G is swapped atomically between cycles:
:meth:`Planner.prepare` builds the new QP (costly, any thread), :meth:`Planner.swap` hands
it over, and the next cycle starts with it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from core.ddpc import DDPCPlanner
from core.errors import ConfigError
from core.hyper import PAPER_DEFAULTS, Hyperparameters
from core.lip_mpc import LIPMPC, LIPConfig, anchor_frame, lip_state_from
from core.model import DataDrivenModel
from core.reference import GaitReference, ddpc_reference, nominal_segment
from core.result import PlanResult
from core.sampler import GridSampler
from core.types import ExoState, PlanSegment

__all__ = ["MODES", "CycleOutcome", "Planner", "PlannerCounters"]

MODES = ("ddpc", "lip", "nominal")


@dataclass(frozen=True)
class CycleOutcome:
    """What one planning cycle produced."""

    segment: PlanSegment | None
    """The new plan, or None (keep the last one)."""
    result: PlanResult | None
    """The QP outcome (None when no QP ran)."""
    reason: str
    """"planned", "failed", "warming_up" (too few grid samples) or "nominal"."""
    cycle_time: float
    """Wall time of the cycle [s]."""


@dataclass
class PlannerCounters:
    """Running counts of a planner (read them between cycles)."""

    cycles: int = 0
    """Cycles run [-]."""
    solves: int = 0
    """QPs solved and accepted [-]."""
    failures: int = 0
    """QPs not accepted [-]."""
    consecutive_failures: int = 0
    """Failures since the last accepted QP [-]."""
    statuses: dict[str, int] = field(default_factory=dict)
    """Count of each failure status [-]."""
    swaps: int = 0
    """Models swapped in [-]."""


class Planner:
    """One planning loop (see the module docstring).

    Args:
        gait: The nominal step (references).
        hyper: DDPC hyperparameters (dt, T_ini, N, weights, limits).
        mode: "ddpc", "lip" or "nominal".
        model: The data-driven model for "ddpc" (may come later through :meth:`swap`).
        lip: LIP-MPC settings for "lip".
        velocity_filter: Low-pass gain of the CoM velocity estimate for "lip" [-].

    Raises:
        ConfigError: Unknown mode, or a model that does not fit the hyperparameters.
    """

    def __init__(
        self,
        gait: GaitReference,
        hyper: Hyperparameters = PAPER_DEFAULTS,
        mode: str = "ddpc",
        model: DataDrivenModel | None = None,
        lip: LIPConfig | None = None,
        velocity_filter: float = 0.5,
    ) -> None:
        if mode not in MODES:
            raise ConfigError(f"unknown planner mode {mode!r}; use one of {MODES}", field="mode")
        self.gait, self.hyper, self.mode = gait, hyper, mode
        self.counters = PlannerCounters()
        self.sampler = GridSampler(hyper.dt, hyper.t_ini)
        self._lock = threading.Lock()
        self._pending: DDPCPlanner | None = None
        self._ddpc = self.prepare(model) if (mode == "ddpc" and model is not None) else None
        self._lip = LIPMPC(lip or LIPConfig()) if mode == "lip" else None
        self._box = np.tile(np.asarray(hyper.cop_half_extent), 2)
        self._count_at_accept = 0
        self._vel = np.zeros(2)
        self._prev_com: tuple[float, np.ndarray] | None = None
        self._alpha = velocity_filter
        self.seq = 0
        self._fed = False
        ratio = hyper.dt / hyper.planner_period
        self._grid_from_cycles = abs(ratio - round(ratio)) < 1e-6 or mode != "ddpc"

    # ----------------------------------------------------------------- model swap
    def prepare(self, model: DataDrivenModel) -> DDPCPlanner:
        """Builds the DDPC QP for ``model`` (costly; call it from any thread)."""
        return DDPCPlanner(model, self.hyper)

    def swap(self, planner: DDPCPlanner) -> None:
        """Hands over a prepared QP; the next cycle starts with it (atomic between cycles)."""
        if planner.hyper is not self.hyper and planner.hyper != self.hyper:
            raise ConfigError("the prepared planner was built with other hyperparameters")
        with self._lock:
            self._pending = planner

    @property
    def model(self) -> DataDrivenModel | None:
        """The model of the QP in use."""
        return self._ddpc.model if self._ddpc is not None else None

    # ----------------------------------------------------------------- per tick
    def observe(self, state: ExoState) -> None:
        """Feeds one control tick (1 kHz): grid sampling and the CoM velocity estimate."""
        self._fed = True
        self._observe(state)

    def _observe(self, state: ExoState) -> None:
        self.sampler.push(state.t, state.mu, state.eta)
        prev = self._prev_com
        if prev is not None and state.t > prev[0]:
            raw = (state.com[:2] - prev[1]) / (state.t - prev[0])
            self._vel += self._alpha * (raw - self._vel)
        self._prev_com = (state.t, np.array(state.com[:2], dtype=float))

    # ----------------------------------------------------------------- per cycle
    def cycle(self, state: ExoState) -> CycleOutcome:
        """One planning cycle from the latest state.

        Returns:
            The outcome; ``segment`` is None when nothing new should be sent.
        """
        c0 = time.perf_counter()
        with self._lock:
            if self._pending is not None:
                self._ddpc, self._pending = self._pending, None
                self._ddpc.reset_warm_start()
                self.counters.swaps += 1
        self.counters.cycles += 1
        if self.mode == "nominal":
            return self._nominal(state, c0)
        if state.t > self.sampler.last_seen:  # the cycle's own state, if observe() lags
            if not self._fed and not self._grid_from_cycles:
                raise ConfigError(
                    f"dt={self.hyper.dt} s is not a multiple of the planner period "
                    f"{self.hyper.planner_period} s: feed observe() at every control tick "
                    "so the past window is sampled on the dt grid",
                    field="dt",
                )
            self._observe(state)
        if self.mode == "lip":
            return self._run_lip(state, c0)
        return self._run_ddpc(state, c0)

    def _nominal(self, state: ExoState, c0: float) -> CycleOutcome:
        hp = self.hyper
        self.seq += 1
        seg = nominal_segment(self.gait, state.stance, state.phase, state.t, hp.dt, hp.N, self.seq)
        return CycleOutcome(seg, None, "nominal", time.perf_counter() - c0)

    def _run_ddpc(self, state: ExoState, c0: float) -> CycleOutcome:
        hp, smp = self.hyper, self.sampler
        if self._ddpc is None or not smp.ready(hp.t_ini):
            return CycleOutcome(None, None, "warming_up", time.perf_counter() - c0)
        u_ini, y_ini = smp.window(hp.t_ini)
        t0 = smp.last_t + hp.dt
        tau0 = max(0.0, state.phase + (t0 - state.t) / self.gait.duration)
        ref = ddpc_reference(self.gait, state.stance, tau0, hp.dt, hp.N)
        shift = self._shift()
        res = self._ddpc.step(
            u_ini,
            y_ini,
            ref.r_eta,
            ref.r_mu,
            ref.r_mu - self._box,
            ref.r_mu + self._box,
            shift=shift,
            stamp=state.t,
        )
        return self._finish(res, t0, state, c0)

    def _shift(self) -> int:
        """Grid samples taken since the last accepted solve (the warm-start shift)."""
        return max(self.sampler.count - self._count_at_accept, 0)

    def _run_lip(self, state: ExoState, c0: float) -> CycleOutcome:
        cfg = self._lip.config
        ref = ddpc_reference(self.gait, state.stance, state.phase, cfg.dt, cfg.N)
        frame = anchor_frame(ref, self.gait)
        x0 = lip_state_from(state, self._vel)
        res = self._lip.plan(x0, frame, ref.r_eta, ref.r_mu, self._box[:2], stamp=state.t)
        return self._finish(res, state.t + cfg.dt, state, c0)

    def _finish(self, res: PlanResult, t0: float, state: ExoState, c0: float) -> CycleOutcome:
        c = self.counters
        if not res.ok:
            c.failures += 1
            c.consecutive_failures += 1
            c.statuses[res.status] = c.statuses.get(res.status, 0) + 1
            return CycleOutcome(None, res, "failed", time.perf_counter() - c0)
        c.solves += 1
        c.consecutive_failures = 0
        self._count_at_accept = self.sampler.count
        self.seq += 1
        seg = res.to_segment(t0, self.seq, state.stance)
        return CycleOutcome(seg, res, "planned", time.perf_counter() - c0)
