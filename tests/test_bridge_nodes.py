"""Device node, planner node and client on one in-process Zenoh network, with the fakes."""

import threading
import time

import msgspec
import numpy as np
import pytest

from bridge import schema as s
from bridge.client import BridgeClient
from bridge.codec import MsgpackCodec
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.keys import DeviceKeys
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import connector, free_port, listener, open_session
from bridge.testing import FakeExoskeleton, FakePlanner
from core.types import Fault, PlanSegment
from tests.waiting import wait_until

LOSS_TIMEOUT = 0.5
"""Planner heartbeat timeout of the rigs that do not test loss detection [s]: the device judges
gaps on arrival times, and a loaded 2-core machine stalls an in-process planner's heartbeat
thread and the device together for over 100 ms (the loss test keeps the 0.1 s default)."""


class Device:
    """An ExoNode on a FakeExoskeleton, ticking in a thread."""

    def __init__(self, session, device_id="d1", **cfg):
        cfg.setdefault("planner_timeout", LOSS_TIMEOUT)
        self.fake = FakeExoskeleton()
        self.node = ExoNode(session, self.fake, ExoNodeConfig(device_id, **cfg))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.node.run, args=(self.stop,), daemon=True)
        self.thread.start()

    def close(self):
        self.stop.set()
        self.thread.join(2.0)
        self.node.close()


def planner(session, device_id="d1", **cfg):
    p = PlannerNode(session, FakePlanner(), PlannerNodeConfig(device_id, **cfg))
    p.start()
    return p


@pytest.fixture
def session():
    sess = open_session(listener(free_port()))
    yield sess
    sess.close()


@pytest.fixture
def rig(session):
    dev = Device(session)
    client = BridgeClient(session, "d1")
    yield session, dev, client
    client.close()
    dev.close()


def test_start_is_refused_without_planner_and_waits_for_first_plan(rig):
    session, dev, client = rig
    assert wait_until(lambda: client.latest_state() is not None)
    res = client.send("start")
    assert res.acked and not res.ok and "planner" in res.message
    assert dev.fake.mode == "idle"
    p = planner(session)
    try:
        assert wait_until(lambda: dev.node.planner.state(time.monotonic()).alive)
        res = client.send("start")
        assert res.ok and res.message.startswith("armed")
        assert wait_until(lambda: dev.fake.mode == "walking")
        assert dev.fake.commands[0][0] == "start" and len(dev.fake.plans) >= 1
        assert wait_until(lambda: dev.node.rung == "plan")
    finally:
        p.stop()


def test_planner_loss_latches_and_restart_needs_reset(session):
    dev = Device(session, planner_timeout=0.1)  # the default: detection at 0.1 s
    client = BridgeClient(session, "d1")
    try:
        _loss_and_restart(session, dev, client)
    finally:
        client.close()
        dev.close()


def _loss_and_restart(session, dev, client):
    p = planner(session)
    assert wait_until(lambda: dev.node.planner.state(time.monotonic()).alive)
    assert client.send("start").ok
    assert wait_until(lambda: dev.fake.mode == "walking")
    p.stop()  # planner killed mid-walk
    assert wait_until(lambda: dev.node.node_faults & Fault.PLANNER_LOST)
    assert wait_until(lambda: dev.fake.mode == "standing")
    assert ("stop", {}) in dev.fake.commands
    assert dev.node.counters.get("planner_lost") == 1
    p2 = planner(session)  # restarted planner: plans arrive but are refused
    try:
        assert wait_until(lambda: dev.node.counters.get("plan_rejected_latched") > 5)
        time.sleep(0.1)
        assert dev.fake.mode == "standing"
        res = client.send("start")
        assert res.acked and not res.ok and "reset" in res.message
        assert client.send("reset").ok
        assert dev.node.faults == 0
        assert dev.fake.mode == "idle"  # a reset alone does not walk
        assert client.send("start").ok
        assert wait_until(lambda: dev.fake.mode == "walking")
        mark = dev.node.state.seq  # the client's view may lag: wait for a state after this
        assert wait_until(lambda: client.latest_state().seq > mark)
        assert client.latest_state().faults & Fault.PLANNER_LOST == 0
    finally:
        p2.stop()


def test_stale_future_and_malformed_plans_are_counted_and_dropped(session):
    # standalone (no planner to follow): the gate's time rules and the decoders alone
    dev = Device(session, require_planner=False)
    client = BridgeClient(session, "d1")
    try:
        _stale_future_and_malformed(session, dev, client)
    finally:
        client.close()
        dev.close()


def _stale_future_and_malformed(session, dev, client):
    codec = MsgpackCodec()
    keys = DeviceKeys("d1")
    assert wait_until(lambda: client.latest_state() is not None and client.latest_state().t > 0.2)
    t = client.latest_state().t
    z = np.zeros
    stale = PlanSegment(t0=t - 1.0, dt=0.02, eta=z((20, 6)), mu=z((20, 4)), seq=1, stamp=t - 1)
    ahead = PlanSegment(t0=t + 5.0, dt=0.02, eta=z((20, 6)), mu=z((20, 4)), seq=2, stamp=t + 5)
    session.put(keys.plan, codec.encode_plan(stale, "d1", "x", 0.0))
    session.put(keys.plan, codec.encode_plan(ahead, "d1", "x", 0.0))
    good = codec.encode_plan(ahead, "d1", "x", 0.0)
    wire = msgspec.msgpack.decode(good)
    bursts = [
        good[:40],
        b"\x00" * 13,
        b"",
        msgspec.msgpack.encode({**wire, "v": 9}),
        msgspec.msgpack.encode({**wire, "eta": np.full(120, np.inf).tobytes()}),
    ]
    for _ in range(20):
        for b in bursts:
            session.put(keys.plan, b)
            session.put(keys.cmd, b)
            session.put(keys.heartbeat("planner"), b)
    c = dev.node.counters
    ok = wait_until(
        lambda: (
            c.get("plan_rejected_stale") == 1
            and c.get("plan_rejected_future") == 1
            and c.get("plan_drop_malformed") == 60
        )
    )
    assert ok, str(c.snapshot())
    # on the command and heartbeat keys a (non-finite) plan is not even the right struct; the
    # two whole plans exceed a heartbeat's size and are dropped unread
    assert wait_until(lambda: c.get("cmd_drop_malformed") == 80)
    assert wait_until(lambda: c.get("planner_hb_drop_malformed") == 60), str(c.snapshot())
    # each round ends with the two whole plans: wait for the last round's, not only the first
    assert wait_until(lambda: c.get("planner_hb_drop_oversize") == 40), str(c.snapshot())
    assert wait_until(lambda: c.get("plan_drop_version") == 20
                      and c.get("plan_drop_nonfinite") == 20), str(c.snapshot())
    assert wait_until(lambda: c.get("cmd_drop_version") == 20), str(c.snapshot())
    assert dev.fake.plans == [] and dev.fake.commands == []
    assert dev.node.faults == Fault.NONFINITE  # latched (informational), walking not blocked
    assert not dev.node.planner.state(time.monotonic()).seen
    assert dev.thread.is_alive() and client.send("ping").ok


def test_estop_latches_until_reset(rig):
    _, dev, client = rig
    assert client.send("estop").ok
    assert dev.node.faults & Fault.ESTOP  # latched when acknowledged; the stop at the next tick
    assert wait_until(lambda: dev.fake.faults & Fault.ESTOP)  # at the device's next tick
    assert dev.fake.mode == "idle"  # it stood: no stop to run
    assert wait_until(lambda: client.latest_state() and client.latest_state().faults & Fault.ESTOP)
    assert not client.send("start").ok
    assert client.send("reset").ok
    assert wait_until(lambda: client.latest_state().faults == 0)


def test_device_refusal_is_acked_with_its_message(rig):
    _, _, client = rig
    res = client.send("set_speed", value=3.0)
    assert res.acked and not res.ok and "outside" in res.message
    assert client.send("set_speed", value=0.2).ok


def test_two_devices_on_one_network_do_not_mix():
    port = free_port()
    sa = open_session(listener(port))
    sb = open_session(connector(port))
    nodes = []
    try:
        da, db = Device(sa, "alpha"), Device(sb, "beta")
        pa, pb = planner(sb, "alpha"), planner(sa, "beta")  # cross-wired on purpose
        ca, cb = BridgeClient(sb, "alpha"), BridgeClient(sa, "beta")
        nodes = [ca, cb, pa, pb, da, db]
        ok = wait_until(lambda: len(da.fake.plans) > 5 and len(db.fake.plans) > 5)
        assert ok, (da.node.counters.snapshot(), db.node.counters.snapshot())
        assert wait_until(lambda: ca.status("device") is not None and cb.status("device"))
        assert ca.status("device").boot == da.node.boot and cb.status("device").boot == db.node.boot
        for dev in (da, db):
            assert dev.node.counters.get("plan_drop_foreign") == 0
        assert pa.counters.get("state_rx") > 0 and pb.counters.get("state_rx") > 0
        # a command to beta never reaches alpha
        assert cb.send("estop").ok
        assert wait_until(lambda: db.fake.faults & Fault.ESTOP)
        assert da.fake.mode == "idle" and not da.fake.faults
        # a message addressed to beta but published on alpha's key is rejected as foreign
        bad = MsgpackCodec().dumps(s.CommandWire(v=1, device="beta", id=1, kind="estop"))
        sa.put(DeviceKeys("alpha").cmd, bad)
        assert wait_until(lambda: da.node.counters.get("cmd_drop_foreign") == 1)
        assert da.fake.mode == "idle"
    finally:
        for n in nodes:
            n.close() if hasattr(n, "close") else n.stop()
        sb.close()
        sa.close()


def test_command_without_device_times_out(session):
    client = BridgeClient(session, "nobody")
    try:
        res = client.send("ping", timeout=0.1)
        assert (res.acked, res.ok) == (False, False) and "no acknowledgement" in res.message
    finally:
        client.close()


def test_planner_settings_apply_between_cycles_and_are_acked(rig):
    session, _dev, client = rig
    p = planner(session)
    try:
        res = client.configure_planner("set_horizon", n=7)
        assert res.acked and res.ok and res.message == "horizon 7"
        assert wait_until(lambda: client.latest_plan() is not None and client.latest_plan().n == 7)
        res = client.configure_planner("set_horizon", n=0)
        assert res.acked and not res.ok and "[1, 1000]" in res.message
        res = client.configure_planner("warp_drive")
        assert not res.ok and "unknown setting" in res.message
        assert p.counters.get("config_ok") == 1 and p.counters.get("config_refused") == 2
    finally:
        p.stop()


class FailingAfter(FakePlanner):
    """Plans normally, then every solve fails (planner alive, no plans)."""

    def __init__(self, good: int):
        super().__init__()
        self.good = good

    def plan(self, state):
        from core.errors import SolverError

        if self.good <= 0:
            raise SolverError("max iterations reached", status="maximum iterations reached")
        self.good -= 1
        return super().plan(state)


def test_failing_planner_walks_down_the_ladder_without_stopping(rig):
    session, dev, client = rig
    p = PlannerNode(session, FailingAfter(good=30), PlannerNodeConfig("d1"))
    p.start()
    try:
        assert wait_until(lambda: dev.node.planner.state(time.monotonic()).alive)
        assert client.send("start").ok
        assert wait_until(lambda: dev.fake.mode == "walking")
        rungs = set()
        assert wait_until(lambda: rungs.add(dev.node.rung) or dev.node.rung == "nominal", 5)
        assert {"plan", "last", "nominal"} <= rungs  # down the ladder, in that order of time
        assert wait_until(lambda: dev.node.faults & Fault.QP_FAILURE)
        assert dev.node.faults == Fault.STALE_PLAN | Fault.QP_FAILURE  # informational only
        assert dev.fake.mode == "walking" and dev.node.counters.get("ladder_to_nominal") == 1
        assert p.counters.get("solve_failed") > 0 and p.counters.get("plan_solved") == 30
    finally:
        p.stop()
