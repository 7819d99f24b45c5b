"""The adapter conformance check passes on the reference device node and catches a bad one."""

import threading

import pytest

from bridge.conformance import run_conformance
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.session import free_port, listener, open_session
from bridge.testing import FakeExoskeleton


@pytest.fixture
def session():
    sess = open_session(listener(free_port()))
    yield sess
    sess.close()


def _device(session, **cfg):
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig("dut", **cfg))
    stop = threading.Event()
    th = threading.Thread(target=node.run, args=(stop,), daemon=True)
    th.start()
    return node, stop, th


def test_reference_device_node_conforms(session):
    node, stop, th = _device(session)
    try:
        report = run_conformance(session, "dut", window=1.0)
    finally:
        stop.set()
        th.join(2)
        node.close()
    assert report.passed, report.table()
    names = [c.name for c in report.checks]
    assert "stale plan rejected and counted" in names and len(names) == 11
    assert node.counters.get("plan_rejected_stale") == 1
    assert node.counters.get("cmd_drop_malformed") == 3
    assert node.counters.get("plan_rejected_boot") == 1
    assert node.counters.get("cmd_drop_oversize") == 1


def test_a_slow_device_fails_the_rate_check(session):
    node, stop, th = _device(session, state_decimation=50)  # 20 Hz
    try:
        report = run_conformance(session, "dut", window=1.0, min_rate=100.0)
    finally:
        stop.set()
        th.join(2)
        node.close()
    failed = [c.name for c in report.checks if not c.passed]
    assert failed == ["state rate"], report.table()
    assert not report.passed and "FAIL" in report.table()


def test_no_device_fails_everything_it_can(session):
    report = run_conformance(session, "ghost", window=0.2)
    assert not report.passed
    assert {c.name for c in report.checks if not c.passed} >= {
        "state rate",
        "heartbeat gap",
        "status with counters",
        "ping acknowledged",
    }
