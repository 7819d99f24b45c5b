"""Operator actions on the fake backend: refusals say why and change nothing."""

import time

import pytest

from console.fake_backend import FakeBackend
from console.session import ConsoleSession, fault_names
from core.types import Fault


def _wait(cond, timeout=5.0):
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
    assert not r.ok and "T=400 is too short" in r.message
    assert session.backend.hyper() == before
    r = session.set_hyper({"N": 25})
    assert r.ok and session.backend.hyper()["N"] == 25
    assert session.log[-1] == "hyperparameters applied: N=25"


def test_estop_latches_until_reset(session):
    assert session.start_walk(0.15, 1.0).ok
    assert _wait(lambda: session.backend.latest_state().mode == "walking")
    assert session.estop().ok
    assert _wait(lambda: session.backend.latest_state().faults & Fault.ESTOP)
    r = session.start_walk(0.15, 1.0)
    assert not r.ok and "reset faults" in r.message
    assert _wait(lambda: session.backend.latest_state().mode == "standing")
    assert session.reset_faults().ok
    assert session.start_walk(0.15, 1.0).ok


def test_poll_logs_fault_edges(session):
    session.estop()
    assert _wait(lambda: session.backend.latest_state().faults & Fault.ESTOP)
    session.poll()
    assert any(m.startswith("fault raised: ESTOP") for m in session.log)
    assert fault_names(Fault.FALL | Fault.QP_FAILURE) == ["FALL", "QP_FAILURE"]


def test_profile_only_while_standing_and_ddpc_needs_g(session):
    assert session.start_walk(0.15, 1.0).ok
    assert _wait(lambda: session.backend.latest_state().mode == "walking")
    r = session.apply_profile("teen-150", 10.0)
    assert not r.ok and "stands" in r.message
    assert session.backend.active_profile().name == "adult-m-180"
    r = session.set_controller("ddpc")
    assert not r.ok and "accepted G" in r.message
    assert not session.fit_model([]).ok


def test_collect_fit_accept_then_ddpc(session):
    assert session.start_collect([0.10, 0.15]).ok
    assert _wait(lambda: len(session.backend.datasets()) == 2)
    assert _wait(lambda: not session.backend.collect_progress().running)
    r = session.fit_model([session.backend.datasets()[0].id])
    assert r.ok, r.message
    m = r.value
    # 2nd-order toy system: rank m*L + n = 4*(10+20) + 2; exact prediction on held-out data
    assert m.rank == 122 and m.rank_required == 120 and m.exciting
    assert m.cond > 1 and m.heldout_rmse < 1e-9
    assert session.accept_model(m.id).ok
    assert session.set_controller("ddpc").ok
    assert _wait(lambda: session.backend.planner_status().controller == "ddpc")


def test_concurrent_clicks_are_serialised(session):
    """Tabs clicking at once: every action completes, the final state is one of them."""
    import threading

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
