"""The DDPC planner hook (offline or online G), called at 100 Hz with the latest state.

A hook is called at 100 Hz with the latest :class:`core.types.ExoState` and returns a
:class:`core.types.PlanSegment` or ``None``. ``None`` keeps the last accepted plan in the
low-level controller, which falls back to the nominal reference once that plan runs out: a
failed QP therefore never reaches the joints; it is counted in :class:`PlannerStats`.

DDPC (paper, section III): the state is sampled on the dt grid (every k-th call); the last
T_ini samples of (mu, eta) fix the initial condition; the references are the paper's
phase-indexed CoM/CoP references at the plan's sample times t_last + (1..N) dt; the CoP box is
the stance sole (with margin) in both foot frames.

Online update (section V-A): the first ``collect_until`` seconds are walked on the nominal
gait while samples accumulate; then G is fitted from the last T samples and rebuilt every
``rebuild_every`` seconds in a background thread (fit + OSQP setup); the new planner is
swapped in at the first cycle after it is ready, never waited for.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from core.ddpc import DDPCPlanner
from core.errors import ConfigError, DdpcError
from core.hyper import Hyperparameters
from core.model import DataDrivenModel
from core.planner_stats import PlannerStats
from core.recentre import DEFAULT_RECENTRING, LateralRecentring, RecentringSpec
from core.reference import PERIODIC_FROM_STEP, GaitReference, ddpc_reference
from core.segments import with_start
from core.types import ExoState, PlanSegment
from core.walk_steps import WALKING, WalkSteps

WINDOW_FROM_STEP = 1
"""First step whose samples may enter the past window: collections drop step 0 (the initial
double support and half step), so G has seen every step from 1 on [-]."""


@dataclass(frozen=True)
class OnlineSpec:
    """The online update of G (paper, section V-A)."""

    collect_until: float = 5.0
    """Device time walked on the nominal gait to collect the first data [s]."""
    T: int = 250
    """Samples in each fit (the latest ones) [samples]."""
    rebuild_every: float = 1.5
    """Period of the G rebuilds [s]."""
    ridge: float = 1e-4
    """Relative ridge of each fit [-]. The window holds a few seconds of one gait, less
    excitation than the offline collection walks: under the paper's push, on tuning models
    100-104 (not among the experiments' seeds), ridge 1e-8 fell on 2 of 5 and held the plans
    at the controller's bound on 22-58 % of the ticks; 1e-5 to 1e-2 fell on none and never
    reached the bound. 1e-4 sits inside that range."""


class _Rebuild(threading.Thread):
    """Fits G from a copy of the window and sets up a new planner, off the planning thread."""

    def __init__(self, u: np.ndarray, y: np.ndarray, hyper: Hyperparameters, ridge: float):
        super().__init__(daemon=True)
        self.u, self.y, self.hyper, self.ridge = u, y, hyper, ridge
        self.planner: DDPCPlanner | None = None
        self.error = ""
        self.ms = 0.0

    def run(self) -> None:
        t0 = time.perf_counter()
        try:
            model = DataDrivenModel.fit(self.u, self.y, self.hyper.t_ini, self.hyper.N,
                                        ridge=self.ridge)
            self.planner = DDPCPlanner(model, self.hyper)
        except DdpcError as exc:
            self.error = exc.message
        self.ms = 1e3 * (time.perf_counter() - t0)


class DdpcHook:
    """DDPC planner hook (see the module docstring).

    Args:
        gait: The nominal step (phase-indexed references).
        hyper: Hyperparameters (T_ini, N, dt must match ``model``).
        model: G built offline, or None with ``online``.
        online: Online update settings (None: G fixed).
        active_from_step: Plan from this many touchdowns on (before: the low-level
            controller's own start plan; default :data:`core.reference.PERIODIC_FROM_STEP`,
            where the walk has reached the periodic gait of the references) [-]. The past
            window may reach back to step 1 (the collection data G is fitted on starts there,
            :class:`sim.collect.ResampleSpec`), never into the double support and half step.
        com_tube: Half width of a (soft, from k >= 1) tube around the CoM xy reference in
            both foot frames [m]; None: only the hyperparameters' CoM bounds.
        recentring: The lateral re-centring (:mod:`core.recentre`), a restoring term for the
            sideways drift of the plans (default :data:`core.recentre.DEFAULT_RECENTRING`);
            None: off (the plain eq. 6 plans).
    """

    source = "ddpc"

    def __init__(self, gait: GaitReference, hyper: Hyperparameters,
                 model: DataDrivenModel | None = None, online: OnlineSpec | None = None,
                 active_from_step: int = PERIODIC_FROM_STEP, com_tube: float | None = None,
                 recentring: RecentringSpec | None = DEFAULT_RECENTRING):
        if model is None and online is None:
            raise DdpcError("DDPC needs a G model or the online update")
        if com_tube is not None and not com_tube > 0:
            raise ConfigError(f"com_tube must be > 0 m or None, got {com_tube}", field="com_tube")
        self._tube = None if com_tube is None else np.where(
            np.arange(6) % 3 == 2, np.inf, float(com_tube))
        self.gait, self.hyper, self.online = gait, hyper, online
        self.active_from_step = active_from_step
        self._window_from = min(active_from_step, WINDOW_FROM_STEP)
        self._last_seg: PlanSegment | None = None
        self.planner = DDPCPlanner(model, hyper) if model is not None else None
        cap = max(hyper.t_ini, online.T if online else 0) + 1
        self._u = np.zeros((cap, 4))
        self._y = np.zeros((cap, 6))
        self.n_samples = 0
        self.active_samples = 0
        """Samples taken from step ``min(active_from_step, 1)`` on: the past window must hold
        only these (G never saw the initial double support and half step; a window reaching
        into them gave one-step prediction errors of 5-15 cm and a 5 cm plan jump at the first
        plan)."""
        self.online_samples = 0
        """Samples of the current unbroken run of walking: the online fit takes its T samples
        from these only (the first walk's step 0 included, as the paper's first 5 s). Before,
        it took the last T samples whatever the mode: after a fall and reset its window held
        the push, the fall, lying and standing, and the G fitted on it made the next DDPC walk
        fall again 1.5 s into planning."""
        self._mu_sum = np.zeros(4)
        self._mu_n = 0
        self._last_sample_t = -np.inf
        self._since_solve = 1
        self._job: _Rebuild | None = None
        self._next_rebuild = online.collect_until if online else np.inf
        self._hb = hyper.cop_half_extent
        self._recentring_spec = recentring
        self.recentring = None if recentring is None else LateralRecentring(
            recentring, hyper.dt, hyper.planner_period)
        """The lateral re-centring's state (None: off)."""
        self._steps = WalkSteps()
        """Step counts within the current walk (a device's step_index counts from its start)."""
        self.seq = 0
        self.stats = PlannerStats()

    def observe(self, s: ExoState) -> None:
        """Every control tick (``walk_session``'s ``on_tick``): accumulates the CoP so that a
        sample holds its mean over the last dt, as the collection data does, and sees every
        mode change: a planner node starved for a moment plans only on the newest of the
        states it drains, and a fall, reset and start inside that moment went unseen (the
        old walk's window and steps went on into the new walk: its first plans were
        rejected as implausible, the device fell in the new walk's first step)."""
        self._walk(s)
        self._mu_sum += s.mu
        self._mu_n += 1

    def _walk(self, s: ExoState) -> None:
        """A new walk: its steps count from 0, and the window, the re-centring and the last
        plan of the walk before are not this walk's."""
        if not self._steps.update(s):
            return
        self.active_samples = 0
        self.online_samples = 0
        self._last_seg = None
        if self._recentring_spec is not None:
            self.recentring = LateralRecentring(self._recentring_spec, self.hyper.dt,
                                                self.hyper.planner_period)  # fmt: skip

    def _sample(self, s: ExoState) -> bool:
        self._walk(s)
        if s.t + 1e-9 < self._last_sample_t + self.hyper.dt:
            return False
        self._u[:-1], self._y[:-1] = self._u[1:], self._y[1:]
        self._u[-1] = self._mu_sum / self._mu_n if self._mu_n else s.mu
        self._y[-1] = s.eta
        self._mu_sum[:] = 0.0
        self._mu_n = 0
        self._last_sample_t = s.t
        self.n_samples += 1
        step = self._steps.of(s)
        if step >= self._window_from:
            self.active_samples += 1
        self.online_samples = self.online_samples + 1 if s.mode == WALKING else 0
        self._since_solve += 1
        if self.recentring is not None and step >= self.active_from_step:
            self.recentring.update(self._lateral_error(s))
        return True

    def _lateral_error(self, s: ExoState) -> float:
        """Measured minus reference CoM y in the stance frame at the state's phase [m] (NaN
        while the step waits for its touchdown: the reference is frozen there)."""
        if s.phase >= 1.0:
            return float("nan")
        r = ddpc_reference(self.gait, s.stance, s.phase, self.hyper.dt, 1).r_eta[0]
        j = 1 if s.stance == 0 else 4
        return float(s.eta[j] - r[j])

    def _online_step(self, t: float) -> None:
        job, on = self._job, self.online
        if job is not None and not job.is_alive():
            self._job = None
            self.stats.rebuild_ms.append(job.ms)
            if job.planner is not None:
                self.planner = job.planner  # atomic swap of G and its QP
                self.stats.rebuilds += 1
            else:
                self.stats.rebuild_errors.append(f"t={t:.2f}s: {job.error}")
        if on is None or self._job is not None or t < self._next_rebuild:
            return
        self._next_rebuild = t + on.rebuild_every
        n = min(self.online_samples, on.T)
        if n < on.T:
            self.stats.rebuild_errors.append(
                f"t={t:.2f}s: only {n} of T={on.T} samples of unbroken walking")
            return
        self._job = _Rebuild(self._u[-n:].copy(), self._y[-n:].copy(), self.hyper, on.ridge)
        self._job.start()

    def __call__(self, s: ExoState) -> PlanSegment | None:
        c0 = time.perf_counter()
        self._sample(s)
        if self.online is not None:
            self._online_step(s.t)
        hp = self.hyper
        if (self.planner is None or self.active_samples < hp.t_ini or s.mode != WALKING
                or self._steps.of(s) < self.active_from_step):
            return None
        t0 = self._last_sample_t + hp.dt
        tau0 = self._phase_at(s, t0)
        ref = ddpc_reference(self.gait, s.stance, tau0, hp.dt, hp.N)
        hx, hy = self._hb
        box = np.array([hx, hy, hx, hy])
        extra = {} if self._tube is None else {
            "eta_lb": ref.r_eta - self._tube, "eta_ub": ref.r_eta + self._tube}
        if self.recentring is not None:
            extra["offset"] = self.recentring.planner_offset()
        res = self.planner.step(self._u[-hp.t_ini:], self._y[-hp.t_ini:], ref.r_eta, ref.r_mu,
                                ref.r_mu - box, ref.r_mu + box, shift=self._since_solve,
                                stamp=s.t, **extra)
        self.stats.record(res, time.perf_counter() - c0)
        if not res.ok:
            return None
        self._since_solve = 0
        self.seq += 1
        seg = with_start(res.to_segment(t0, self.seq, s.stance),
                         *self._start_point(s, t0 - hp.dt))
        self._last_seg = seg
        return seg

    def _phase_at(self, s: ExoState, t: float) -> float:
        """The time-based phase at ``t``; while the step waits for its touchdown (phase
        frozen at 1), the plan starts at the end of the *current* step: a reference already
        in the next step would put the CoP box on the foot still in the air (measured: a
        200 ms late touchdown then pulled the CoM 5 cm sideways and the walk fell)."""
        if s.phase >= 1.0:
            return 1.0
        return max(0.0, s.phase + (t - s.t) / self.gait.duration)

    def _start_point(self, s: ExoState, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Where a new plan starts at time ``t`` (its last measured sample's time): on the
        previous plan where it covers ``t``, else on the reference."""
        last = self._last_seg
        if last is not None and last.covers(t):
            return last.sample(t)
        tau = self._phase_at(s, t)
        ref = ddpc_reference(self.gait, s.stance, tau, self.hyper.dt, 1)
        return ref.r_eta[0], ref.r_mu[0]

    def close(self) -> None:
        """Waits for a rebuild still running (end of a run)."""
        if self._job is not None:
            self._job.join()
