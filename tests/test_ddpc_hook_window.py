"""The DDPC hook plans only from a past window inside the gait G was fitted on."""

from __future__ import annotations

import numpy as np

from core.ddpc_hook import DdpcHook, OnlineSpec
from core.hyper import Hyperparameters
from core.reference import GaitReference
from core.result import PlanResult
from core.types import LEFT, ExoState


class RecordingPlanner:
    """Stands in for the QP: records the past window of every step and plans the reference."""

    def __init__(self) -> None:
        self.windows: list[np.ndarray] = []

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift=1, stamp=0.0, **_):
        self.windows.append(np.array(y_ini))
        return PlanResult("solved", True, r_mu, r_eta, 0.0, 1, 1e-4, 1e-4, 0.0, 0.0, 0.0,
                          0.02, "ddpc", stamp)


def _gait() -> GaitReference:
    z = np.zeros((3, 8))
    return GaitReference(0.15, 0.2, 1.0, 0.85, z, z, z, z)


def test_first_plan_waits_for_a_full_window_of_trained_steps():
    hp = Hyperparameters()  # T_ini 10, dt 0.02 s
    hook = DdpcHook(_gait(), hp, online=OnlineSpec(collect_until=1e9), active_from_step=1)
    hook.planner = RecordingPlanner()
    first_plan_t = None
    for k in range(200):  # 100 Hz calls; step 1 starts at t = 1.0 s
        t = 0.01 * k
        step = 0 if t < 1.0 - 1e-9 else 1
        s = ExoState(t=t, mode="walking", stance=LEFT, phase=(t % 1.0), step_index=step,
                     eta=np.full(6, float(step)), mu=np.zeros(4))
        hook.observe(s)
        if hook(s) is not None and first_plan_t is None:
            first_plan_t = t
    windows = hook.planner.windows
    assert windows, "the hook never planned"
    # Every window the QP saw holds only step-1 samples (marker 1), never the half step.
    assert all((w == 1.0).all() for w in windows)
    # Samples at t = 1.00, 1.02, ..., 1.18: the 10th is taken at 1.18 s.
    assert abs(first_plan_t - (1.0 + (hp.t_ini - 1) * hp.dt)) < 1e-9
    assert hook.active_samples == 50


def test_default_plans_from_the_periodic_gait_with_a_window_from_step_1():
    """By default planning starts at step 2 (core.reference.PERIODIC_FROM_STEP): the walk's
    start steps are not the periodic gait of the reference; the window may hold step-1
    samples, which G's collection data holds too, but never step 0."""
    from core.reference import PERIODIC_FROM_STEP

    assert PERIODIC_FROM_STEP == 2
    hook = DdpcHook(_gait(), Hyperparameters(), online=OnlineSpec(collect_until=1e9))
    hook.planner = RecordingPlanner()
    planned = []
    for k in range(300):  # step 0 until 1 s, step 1 until 2 s, then step 2
        t = 0.01 * k
        step = int(t + 1e-9)
        s = ExoState(t=t, mode="walking", stance=step % 2, phase=(t % 1.0), step_index=step,
                     eta=np.full(6, float(step)), mu=np.zeros(4))
        hook.observe(s)
        if hook(s) is not None:
            planned.append(t)
    assert planned and abs(planned[0] - 2.0) < 1e-9  # at once: the window is full
    first = hook.planner.windows[0]
    assert (first[:-1] == 1.0).all() and (first[-1] == 2.0).all()  # steps 1 and 2, never 0


class BoundsPlanner(RecordingPlanner):
    """Records the CoM bounds the hook passes."""

    def __init__(self) -> None:
        super().__init__()
        self.bounds: list[tuple] = []

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, eta_lb=None, eta_ub=None,
             shift=1, stamp=0.0, **_):
        self.bounds.append((np.array(r_eta), eta_lb, eta_ub))
        return super().step(u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift, stamp)


def _walk_hook(hook: DdpcHook, steps: int = 150) -> None:
    for k in range(steps):
        t = 0.01 * k
        hook(ExoState(t=t, mode="walking", stance=LEFT, phase=t % 1.0, step_index=2,
                      eta=np.zeros(6), mu=np.zeros(4)))


def test_com_tube_bounds_xy_around_the_reference_and_leaves_z_free():
    hook = DdpcHook(_gait(), Hyperparameters(), online=OnlineSpec(collect_until=1e9),
                    com_tube=0.015)
    hook.planner = BoundsPlanner()
    _walk_hook(hook)
    assert hook.planner.bounds
    for r_eta, lb, ub in hook.planner.bounds:
        np.testing.assert_allclose(ub - r_eta, np.tile([0.015, 0.015, np.inf] * 2, (20, 1)))
        np.testing.assert_allclose(r_eta - lb, np.tile([0.015, 0.015, np.inf] * 2, (20, 1)))
    plain = DdpcHook(_gait(), Hyperparameters(), online=OnlineSpec(collect_until=1e9))
    plain.planner = BoundsPlanner()
    _walk_hook(plain)
    assert all(lb is None and ub is None for _, lb, ub in plain.planner.bounds)


def test_com_tube_must_be_positive():
    import pytest

    from core.errors import ConfigError

    with pytest.raises(ConfigError, match="com_tube"):
        DdpcHook(_gait(), Hyperparameters(), online=OnlineSpec(collect_until=1e9), com_tube=0.0)


def test_online_fit_takes_only_an_unbroken_run_of_walking(monkeypatch):
    """A walk, a fall, lying, a reset and standing, a new walk: the online rebuilds fit on
    walking samples only, and after the fall not before T new ones (before, the window held
    the fall and the stand, and the G fitted on it made the next DDPC walk fall again)."""
    import core.ddpc_hook as dh

    fits: list[np.ndarray] = []
    fit_t: list[float] = []
    now = [0.0]

    class FakeRebuild:
        def __init__(self, u, y, hyper, ridge):
            fits.append(y.copy())
            fit_t.append(now[0])
            self.planner, self.error, self.ms = RecordingPlanner(), "", 1.0

        def start(self):
            pass

        def is_alive(self):
            return False

    monkeypatch.setattr(dh, "_Rebuild", FakeRebuild)
    spec = OnlineSpec(collect_until=1.0, T=100, rebuild_every=0.5)
    hook = DdpcHook(_gait(), Hyperparameters(), online=spec)
    t = 0.0
    phases = [("walking", 1.0, 4.0), ("walking", 66.0, 0.3), ("fallen", 99.0, 2.0),
              ("idle", 77.0, 1.0), ("walking", 2.0, 2.5)]  # (mode, eta marker, seconds)
    for mode, marker, seconds in phases:
        for _ in range(round(seconds / 0.01)):
            t += 0.01
            now[0] = t
            s = ExoState(t=t, mode=mode, stance=LEFT, phase=(t % 1.0), step_index=int(t),
                         eta=np.full(6, marker), mu=np.zeros(4))
            hook.observe(s)
            hook(s)
    assert fits and all(set(np.unique(y)) <= {1.0, 66.0, 2.0} for y in fits)  # walking only
    after = [k for k, y in enumerate(fits) if (y == 2.0).any()]
    assert after and all((fits[k] == 2.0).all() for k in after)  # T new samples, none before
    # the new walk starts at 7.3 s: T = 100 samples of 0.02 s take it to 9.3 s
    assert fit_t[after[0]] > 9.28 and all(fit_t[k] < 7.3 for k in range(after[0]))
    errs = [e for e in hook.stats.rebuild_errors if "unbroken walking" in e]
    assert errs  # the rebuilds skipped while lying and standing say why


def test_a_new_walk_is_seen_even_when_its_start_falls_between_two_plans():
    """The planner node drains every state through ``observe`` but plans on the newest only:
    starved for 0.1 s, it never planned on the fall, the reset or the start. The new walk
    must still count its steps from 0 and fill a new window (before, the old walk's window
    and step count went on and DDPC planned in the new walk's initial double support)."""
    hp = Hyperparameters()
    hook = DdpcHook(_gait(), hp, online=OnlineSpec(collect_until=1e9), active_from_step=1)
    hook.planner = RecordingPlanner()
    planned = []
    t, step = 0.0, 0
    timeline = [("walking", 4.0), ("fallen", 0.06), ("idle", 0.03), ("walking", 1.5)]
    for mode, seconds in timeline:
        for _ in range(round(seconds / 0.001)):
            t += 0.001
            if mode == "walking" and t % 1.0 < 0.001:
                step += 1  # one touchdown per second, counted by the device since it started
            s = ExoState(t=t, mode=mode, stance=LEFT, phase=(t % 1.0), step_index=step,
                         eta=np.zeros(6), mu=np.zeros(4))
            hook.observe(s)
            starved = 4.0 < t < 4.1
            if round(t * 1000) % 10 == 0 and not starved and hook(s) is not None:
                planned.append(t)
    assert any(t < 4.0 for t in planned)  # the first walk planned
    # the new walk starts at 4.09 s: its step 1 begins at its first touchdown (5.0 s) and its
    # window needs T_ini samples of it, so no plan before 5.18 s
    after = [t for t in planned if t > 4.0]
    assert after and min(after) > 5.0 + (hp.t_ini - 1) * hp.dt - 1e-6, min(after)
