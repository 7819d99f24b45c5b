"""The lean recording's reduction: which samples become rows, footholds and view rows."""

import numpy as np
import pytest

from console.lean import MODE_CODES, Reducer
from core.types import ExoState, Fault, PlanSegment


def _states(n=100, t0=0.0):
    out = []
    for k in range(n):
        out.append(ExoState(
            t=t0 + k * 1e-3, seq=k, eta=np.full(6, k * 1e-3), mu=np.full(4, -k * 1e-3),
            com=np.array([k * 1e-3, 0.0, 0.84]), foot_l=np.array([k * 1e-4, 0.1, 0.0]),
            foot_r=np.array([0.0, -0.1, 0.0]), mode="walking" if k >= 35 else "standing",
            step_index=1 if k >= 62 else 0, stance=1 if k >= 62 else 0,
            faults=Fault.ESTOP if k >= 80 else 0,
        ))  # fmt: skip
    return out


def _reduce(states, cut, plans=(), config=1):
    r = Reducer()
    parts = [r.reduce(states[a : a + cut], list(plans) if a == 0 else [], config)
             for a in range(0, len(states), cut)]  # fmt: skip
    return r, parts


def test_rows_are_the_grid_plus_every_change():
    states = _states()
    _, (lean,) = _reduce(states, 100)
    ms = np.round(lean.rows.t_ns / 1e6).astype(int)
    # grid slots of 20 ms open at 0, 20, 40, 60, 80; changes at 35 (mode), 62 (step, stance),
    # 80 (e-stop: on the grid already)
    assert ms.tolist() == [0, 20, 35, 40, 60, 62, 80]
    assert lean.rows.flags[:, 0].tolist() == [1, 1, 2, 2, 2, 2, 2]
    assert lean.rows.flags[-1].tolist() == [MODE_CODES["walking"], 1, 1, Fault.ESTOP, 1]
    np.testing.assert_array_equal(lean.rows.eta[:, 0], ms * 1e-3)
    np.testing.assert_array_equal(lean.rows.mu[:, 0], -ms * 1e-3)
    # footholds: the first sample, the mode change, the stance switch
    assert np.round(lean.footholds.t_ns / 1e6).astype(int).tolist() == [0, 35, 62]
    np.testing.assert_array_equal(lean.footholds.feet[:, 0], [0.0, 35 * 1e-4, 62 * 1e-4])
    # view grid of 100 ms: the first sample only
    assert len(lean.view) == 1


@pytest.mark.parametrize("cut", [1, 7, 33])
def test_rows_do_not_depend_on_batching(cut):
    states = _states()
    _, (whole,) = _reduce(states, 100)
    _, parts = _reduce(states, cut)
    t = np.concatenate([p.rows.t_ns for p in parts])
    np.testing.assert_array_equal(t, whole.rows.t_ns)
    np.testing.assert_array_equal(np.concatenate([p.rows.flags for p in parts]), whole.rows.flags)
    np.testing.assert_array_equal(np.concatenate([p.footholds.t_ns for p in parts]),
                                  whole.footholds.t_ns)  # fmt: skip


def test_reference_is_the_newest_plan_stamped_before():
    states = _states()
    eta = np.tile(np.arange(20.0)[:, None], (1, 6))  # point k of the plan is k
    plan = PlanSegment(0.030, 0.02, eta, np.zeros((20, 4)), stamp=0.030)
    _, (lean,) = _reduce(states, 100, plans=[plan])
    ref = lean.rows.ref[:, 0]
    ms = np.round(lean.rows.t_ns / 1e6)
    assert np.isnan(ref[ms < 30]).all()
    np.testing.assert_allclose(ref[ms >= 30], (ms[ms >= 30] - 30) / 20, atol=1e-12)


def test_a_device_clock_restart_keeps_session_time_and_counts_an_epoch():
    r = Reducer()
    a = r.reduce(_states(50, t0=5.0), [], 1)
    b = r.reduce(_states(50, t0=0.0), [], 1)  # the rebuilt device starts at t = 0
    last_a = int(a.rows.t_ns[-1])
    assert b.restarts and b.restarts[0][0] == 5_049_000_000
    assert int(b.rows.t_ns[0]) == 5_050_000_000  # 1 ms after the last sample
    assert last_a < b.rows.t_ns[0]
    assert b.footholds.epoch.tolist()[0] == 1 and a.footholds.epoch.tolist() == [0, 0]
    assert b.footholds.t_ns[0] == b.rows.t_ns[0]  # a foothold at the restart


def test_view_rows_draw_no_plan_for_a_fallen_device():
    states = _states(300)
    for s in states[150:]:
        s.mode = "fallen"
    plan = PlanSegment(0.0, 0.02, np.zeros((20, 6)), np.zeros((20, 4)), stamp=0.0)
    _, (lean,) = _reduce(states, 300, plans=[plan])
    assert [p is not None for p in lean.view.plans] == [True, True, False]
