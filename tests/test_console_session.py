"""Operator actions on the fake backend: refusals say why and change nothing; E-STOP and
stop never wait for a long action; a change that needs a new G waits for its accept."""

import threading
import time

import pytest

from console.fake_backend import FakeBackend
from console.session import ConsoleSession, fault_advice, fault_names
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.types import Fault


def _wait(cond, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def session(tmp_path):
    be = FakeBackend(speed=10.0, data_dir=tmp_path)
    yield ConsoleSession(be)
    be.close()


def test_invalid_hyperparameter_leaves_planner_untouched(session):
    before = session.backend.hyper()
    r = session.set_hyper({"N": -3})
    assert not r.ok and "N must be a positive integer" in r.message
    r = session.set_hyper({"N": 200, "T_ini": 10})
    assert not r.ok and "T=400 is too small" in r.message
    r = session.set_hyper({"T_ini": 0})
    assert not r.ok and r.message.startswith("T_ini must be a positive integer")  # page name
    assert session.backend.hyper() == before
    r = session.set_hyper({"N": 25})
    assert r.ok and session.backend.hyper()["N"] == 25
    assert session.log[-1] == "hyperparameters applied: N=25"


def test_fake_backend_validates_with_hyperparameters_only(session):
    """One contract: what core.hyper refuses the fake refuses with the same message, and
    what core accepts the fake accepts (the fake's own copy of the rules was 1 sample off)."""
    rows = 4 * 10 + 6 * 10 + 4 * 20  # regressor rows for T_ini=10, N=20
    edge = rows + 10 + 20 - 1  # smallest T core accepts
    Hyperparameters(T=edge)
    assert session.set_hyper({"T": edge}).ok
    with pytest.raises(ConfigError) as core:
        Hyperparameters(T=edge - 1)
    r = session.set_hyper({"T": edge - 1})
    assert not r.ok and r.message == core.value.message
    r = session.set_hyper({"dt": 0.0205})
    assert not r.ok and "multiple of the control period" in r.message


def test_estop_latches_until_reset_and_names_the_fault(session):
    assert session.start_walk(0.15, 1.0).ok  # returns once the device walks
    assert session.backend.latest_state().mode == "walking"
    assert session.estop().ok
    assert _wait(lambda: session.backend.latest_state().faults & Fault.ESTOP)
    r = session.start_walk(0.15, 1.0)
    assert not r.ok and "ESTOP latched" in r.message and "*Reset faults*" in r.message
    assert _wait(lambda: session.backend.latest_state().mode == "standing")
    assert session.reset_faults().ok
    assert session.start_walk(0.15, 1.0).ok


def test_fault_advice_names_faults_and_the_button():
    text = fault_advice(Fault.FALL | Fault.LIMIT, "fallen")
    assert "**FALL** (the device fell)" in text and "**LIMIT**" in text
    assert "press *Reset faults*" in text and "0x" not in text
    assert "wait until the device stands" in fault_advice(Fault.STALE_PLAN, "walking")
    assert fault_advice(0, "standing") == ""


def test_push_is_refused_unless_walking_or_standing(session):
    assert _wait(lambda: session.backend.latest_state() is not None)
    assert session.push(40.0, 0.2).ok  # standing
    assert session.estop().ok
    assert _wait(lambda: session.backend.latest_state().faults & Fault.ESTOP)
    r = session.push(40.0, 0.2)
    assert not r.ok and "push refused" in r.message


def test_poll_logs_fault_edges(session):
    session.estop()
    assert _wait(lambda: session.backend.latest_state().faults & Fault.ESTOP)
    session.poll()
    assert any(m.startswith("fault raised: ESTOP") for m in session.log)
    assert session.fault_edges == 1
    assert fault_names(Fault.FALL | Fault.QP_FAILURE) == ["FALL", "QP_FAILURE"]


def test_profile_only_while_standing_and_ddpc_needs_g(session):
    assert session.start_walk(0.15, 1.0).ok
    r = session.apply_profile("teen-150", 10.0)
    assert not r.ok and "stands" in r.message
    assert session.backend.active_profile().name == "adult-m-180"
    r = session.set_controller("ddpc")
    assert not r.ok and "accepted G" in r.message
    assert not session.fit_model([]).ok


def _accepted_g(session):
    assert session.start_collect([0.10, 0.15]).ok
    assert _wait(lambda: len(session.backend.datasets()) == 2)
    assert _wait(lambda: not session.backend.collect_progress().running)
    assert session.backend.collect_progress().fraction == 1.0
    r = session.fit_model([session.backend.datasets()[0].id])
    assert r.ok, r.message
    assert session.backend.candidate().id == r.value.id
    assert session.accept_model(r.value.id).ok
    assert session.backend.candidate() is None
    return r.value


def test_collect_fit_accept_then_ddpc(session):
    m = _accepted_g(session)
    # 2nd-order toy system: rank m*L + n = 4*(10+20) + 2; exact prediction on held-out data
    assert m.rank == 122 and m.rank_required == 120 and m.exciting
    assert m.cond > 1 and m.heldout_rmse < 1e-9
    assert session.set_controller("ddpc").ok
    assert _wait(lambda: session.backend.planner_status().controller == "ddpc")
    assert session.backend.planner_status().in_force.model_id == m.id


def test_a_change_that_needs_a_new_g_waits_for_its_accept(session):
    g = _accepted_g(session)
    assert session.set_controller("ddpc").ok
    r = session.set_hyper({"N": 25, "Q": (2.0,) * 6})
    assert r.ok and "needs a new G" in r.message and "*Accept G*" in r.message
    new = r.value
    assert new.N == 25 and new.id != g.id
    be = session.backend
    assert be.hyper()["N"] == 20 and be.hyper()["Q"] == (200.0, 200.0, 1.0, 200.0, 200.0, 1.0)
    assert be.candidate().id == new.id
    assert _wait(lambda: be.planner_status().model_id == g.id)  # the old G still runs
    assert session.accept_model(new.id).ok
    assert be.hyper()["N"] == 25 and be.hyper()["Q"] == (2.0,) * 6  # the whole change
    assert _wait(lambda: be.planner_status().model_id == new.id)


class _SlowFit(FakeBackend):
    """A fake whose G rebuild runs until released (a long action holding the lock)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.release = threading.Event()
        self.entered = threading.Event()

    def fit_model(self, dataset_ids, predictor="pinv"):
        self.entered.set()
        self.release.wait(60.0)
        return super().fit_model(dataset_ids, predictor)


@pytest.mark.parametrize("action", ["estop", "stop_walk"])
def test_estop_and_stop_do_not_wait_for_a_long_action(tmp_path, action):
    """Regression: every action, E-STOP included, ran under one lock, so an E-STOP waited
    for a G rebuild (or a profile switch, a collection start) to finish."""
    be = _SlowFit(speed=10.0, data_dir=tmp_path)
    s = ConsoleSession(be)
    try:
        assert s.start_walk(0.15, 1.0).ok
        rebuild = threading.Thread(target=s.fit_model, args=(["x"],))
        rebuild.start()
        assert be.entered.wait(10.0)
        done = []
        t = threading.Thread(target=lambda: done.append(getattr(s, action)()))
        t.start()
        t.join(timeout=10.0)  # the rebuild is still held: on the old code this never returns
        assert done and done[0].ok, "the action waited for the G rebuild"
        assert rebuild.is_alive()
        if action == "estop":
            assert _wait(lambda: be.latest_state().faults & Fault.ESTOP)
        assert _wait(lambda: be.latest_state().mode == "standing")
    finally:
        be.release.set()
        rebuild.join(10.0)
        be.close()


def test_concurrent_clicks_are_serialised(session):
    """Tabs clicking at once: every action completes, the final state is one of them."""
    results = []

    def click(n):
        results.append(session.set_hyper({"N": n, "T_ini": 10}))
        results.append(session.estop())
        results.append(session.reset_faults())

    threads = [threading.Thread(target=click, args=(n,)) for n in (21, 22, 23, 24, 25, 26)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=10)
    assert len(results) == 18 and all(r.ok for r in results)
    assert session.backend.hyper()["N"] in (21, 22, 23, 24, 25, 26)
    assert sum(m.startswith("hyperparameters applied") for m in session.log) == 6
