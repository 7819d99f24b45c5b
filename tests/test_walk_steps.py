"""Planners count steps within the walk, not since the device started.

Found in the console: the device walked its collection walks (24 steps) before the DDPC walk,
so the hook's "plan from step 2" held from the first step of the new walk; DDPC planned the
non-periodic start that G was never fitted on and the device fell 1.1 s into the walk. The
reference here is the same walk seen by a fresh hook on a device that never walked before:
a walk that follows standing states with step_index 24 must give the same plans, bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core.ddpc_hook import DdpcHook
from core.lip_hook import LipHook
from core.model import DataDrivenModel
from core.reference import PERIODIC_FROM_STEP
from core.synthetic import lip_walk_data
from core.types import ExoState
from core.walk_steps import WalkSteps
from experiments.controllers import hyper_for
from sim.exoskeleton import SimulatedExoskeleton
from sim.walk_session import SessionConfig, walk_session

BEFORE = 24
"""Steps the device walked before (the console's two collection walks) [-]."""


@pytest.fixture(scope="module")
def walk():
    """A 4.5 s nominal walk's states (every tick) and what a DDPC hook needs."""
    hp = hyper_for(10, 20, 0.02, 400)
    mu, eta = lip_walk_data(hp.T, hp.dt, seed=0)  # a LIP G: plausible plans, cheap to fit
    model = DataDrivenModel.fit(mu, eta, hp.t_ini, hp.N, ridge=1e-8)
    exo = SimulatedExoskeleton("default")
    states: list[ExoState] = []
    walk_session(exo, SessionConfig(duration=4.5), None, states.append)
    return states, exo.gait_reference, hp, model


def _after_standing(states: list[ExoState]) -> list[ExoState]:
    """The same walk on a device that stood 3 s after walking ``BEFORE`` steps (earlier
    device times, so the walk's own times and sample instants are unchanged)."""
    first = states[0]
    stand = [dataclasses.replace(first, t=first.t - 0.001 * j, seq=0, mode="standing",
                                 step_index=BEFORE) for j in range(3000, 0, -1)]  # fmt: skip
    moved = [dataclasses.replace(s, step_index=s.step_index + BEFORE) for s in states]
    return stand + moved


def _plans(hook, states: list[ExoState]) -> dict[float, object]:
    """Observe every state, plan on the first of each 10 ms slot (as the planner node)."""
    out, slot = {}, None
    for s in states:
        hook.observe(s)
        k = int(np.floor(s.t / 0.01 + 1e-6))
        if k != slot:
            slot = k
            out[s.t] = hook(s)
    return out


def test_walk_steps_count_from_the_walk_start():
    steps = WalkSteps()
    seen = []
    for mode, index in [("walking", 0), ("walking", 3), ("stopping", 4), ("standing", 5),
                        ("walking", 5), ("walking", 7), ("estop", 8), ("walking", 9)]:
        began = steps.update(ExoState(mode=mode, step_index=index))
        seen.append((began, steps.of(ExoState(mode=mode, step_index=index))))
    # walking from the first state: the device's own count; each restart counts from 0
    assert seen == [(False, 0), (False, 3), (False, 4), (False, 5), (True, 0), (False, 2),
                    (False, 3), (True, 0)]


def test_ddpc_plans_a_walk_after_earlier_walks_as_the_first_walk(walk):
    states, gait, hp, model = walk
    first = _plans(DdpcHook(gait, hp, model), states)
    later = _plans(DdpcHook(gait, hp, model), _after_standing(states))
    solved = {t for t, seg in first.items() if seg is not None}
    assert len(solved) > 80, "the first walk must plan for the comparison to mean much"
    assert {t for t, seg in later.items() if seg is not None} == solved
    for t in solved:
        np.testing.assert_array_equal(later[t].eta, first[t].eta, err_msg=f"t={t:.3f}")
        np.testing.assert_array_equal(later[t].mu, first[t].mu, err_msg=f"t={t:.3f}")
    start = min(s.t for s in states if s.step_index >= PERIODIC_FROM_STEP)
    assert min(solved) >= start  # nothing planned in the walk's start steps


def test_lip_mpc_waits_for_the_periodic_gait_of_a_later_walk(walk):
    states, gait, _, _ = walk
    plans = _plans(LipHook(gait), _after_standing(states))
    start = min(s.t for s in states if s.step_index >= PERIODIC_FROM_STEP)
    planned = [t for t, seg in plans.items() if seg is not None]
    assert planned and min(planned) >= start
