"""The device follows the live planner *process*, not whoever holds the planner's name.

Two gaps of the hardened bridge (issue 12), each with a test that fails without its fix:

* impersonation: a peer allowed to publish as the planner (it holds the certificate) learns the
  live planner's boot id from its heartbeats and publishes under it: a plausible plan, or
  heartbeats that keep a dead planner "alive". The planner signs its messages with a key made
  at its start, the boot id being the key's fingerprint (:mod:`bridge.signing`);
* a heartbeat gap that a starved control loop never looked at (it read the monitor before the
  gap and after the next beat): judged on arrival times, it latches PLANNER_LOST.
"""

import threading
import time

import msgspec
import pytest

from bridge import schema as s
from bridge.client import BridgeClient
from bridge.codec import MsgpackCodec
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.keys import DeviceKeys
from bridge.liveness import HeartbeatMonitor
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import free_port, listener, open_session
from bridge.signing import BootSigner, SignatureCheck, boot_of, is_signed_boot
from bridge.testing import FakeExoskeleton, FakePlanner
from core.types import Fault
from tests.waiting import wait_until

CODEC = MsgpackCodec()


@pytest.fixture
def session():
    sess = open_session(listener(free_port()))
    yield sess
    sess.close()


class _Rig:
    """A device node (fake backend) ticking in a thread and a signing planner node."""

    def __init__(self, session, **cfg):
        # A 0.5 s planner timeout (the console's stack uses 1 s): with 0.1-0.15 s a loaded
        # machine (a test run beside the browser suite) let the live planner's beats lapse
        # before the walk began (PLANNER_LOST latched, start refused).
        cfg.setdefault("planner_timeout", 0.5)
        self.fake = FakeExoskeleton()
        self.node = ExoNode(session, self.fake, ExoNodeConfig("d1", **cfg))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.node.run, args=(self.stop,), daemon=True)
        self.thread.start()
        self.planner = PlannerNode(session, FakePlanner(), PlannerNodeConfig("d1"))
        self.planner.start()
        self.client = BridgeClient(session, "d1")

    def close(self):
        self.client.close()
        self.planner.stop()
        self.stop.set()
        self.thread.join(2.0)
        self.node.close()


def test_signatures_bind_messages_to_the_process_whose_key_the_boot_id_is():
    a, b = BootSigner(), BootSigner()
    check = SignatureCheck()
    assert is_signed_boot(a.boot) and a.boot == boot_of(a.public) and a.boot != b.boot
    msg = b"a plan"
    assert check.valid(a.boot, msg, a.attachment(msg))
    assert not check.valid(a.boot, msg, None)  # unsigned under a signed id
    assert not check.valid(a.boot, msg, b.attachment(msg))  # someone else's key
    assert not check.valid(a.boot, b"another plan", a.attachment(msg))  # altered payload
    forged = a.public + b.attachment(msg)[32:]  # a's key, b's signature
    assert not check.valid(a.boot, msg, forged)
    assert check.valid("0123456789ab", msg, None)  # the older unsigned kind: nothing to check


def test_a_forged_plan_under_the_live_planners_boot_is_refused(session):
    rig = _Rig(session)
    keys = DeviceKeys("d1")
    genuine: list[bytes] = []
    sub = session.declare_subscriber(keys.plan, lambda smp: genuine.append(smp.payload.to_bytes()))
    try:
        assert wait_until(lambda: rig.node.planner.state(time.monotonic()).alive)
        assert rig.node.planner.boot == rig.planner.boot
        assert rig.client.send("start").ok
        assert wait_until(lambda: rig.fake.mode == "walking" and len(genuine) > 5)
        # a copy of the live planner's latest plan, renumbered far ahead: plausible in every
        # respect the gate checks (boot, source, time, CoM), published without its signature
        wire = msgspec.msgpack.decode(genuine[-1], type=s.PlanWire)
        forged = msgspec.structs.replace(wire, seq=wire.seq + 10**9)
        rx = rig.node.counters.get("plan_rx")
        for _ in range(5):
            session.put(keys.plan, CODEC.dumps(forged))
            time.sleep(0.01)
        assert wait_until(lambda: rig.node.counters.get("plan_rx") >= rx + 5)
        time.sleep(0.05)  # the loop takes them at its next ticks
        assert all(p.seq < 10**9 for p in rig.fake.plans)  # none reached the controller
        assert rig.node.counters.get("plan_rejected_signature") >= 5
        assert rig.node.counters.get("plan_accepted") > 0  # the genuine ones still do
        assert rig.node.faults == 0
    finally:
        sub.undeclare()
        rig.close()


def test_forged_heartbeats_do_not_keep_a_dead_planner_alive(session):
    rig = _Rig(session)
    keys = DeviceKeys("d1")
    try:
        assert wait_until(lambda: rig.node.planner.state(time.monotonic()).alive)
        assert rig.client.send("start").ok
        assert wait_until(lambda: rig.fake.mode == "walking"), f"faults {rig.node.faults:#x}"
        boot = rig.planner.boot
        rig.planner.stop()  # the live planner dies; a holder of its certificate beats on
        stop = threading.Event()

        def forge():
            seq = 10**6
            while not stop.is_set():
                seq += 1
                hb = s.HeartbeatWire(v=s.SCHEMA_VERSION, device="d1", node="planner", boot=boot,
                                     seq=seq, wall=time.time(), t=0.0, mode="planning",
                                     faults=0)  # fmt: skip
                session.put(keys.heartbeat("planner"), CODEC.dumps(hb))
                time.sleep(0.01)

        forger = threading.Thread(target=forge, daemon=True)
        forger.start()
        try:
            assert wait_until(lambda: rig.node.faults & Fault.PLANNER_LOST, timeout=5.0)
            assert wait_until(lambda: rig.fake.mode == "standing")
            assert rig.node.counters.get("planner_hb_drop_signature") > 0
        finally:
            stop.set()
            forger.join(1.0)
    finally:
        rig.close()


def test_a_heartbeat_gap_the_monitor_was_not_asked_about_is_a_lapse():
    m = HeartbeatMonitor(timeout=0.1)
    assert m.take("b", 1.0) == "live"
    assert m.take("b", 1.05) == "live"
    assert m.take("b", 1.30) == "lapsed"  # 250 ms of silence that nobody looked at
    peer = m.state(1.31)
    assert peer.alive and peer.lapsed  # alive now, but it was lost meanwhile
    assert m.take("b", 1.32) == "live" and m.state(1.33).lapsed  # latched
    m.clear()
    assert not m.state(1.33).lapsed


def test_a_starved_loop_still_latches_a_same_boot_heartbeat_gap(session):
    # The loop is not running: each step() is one tick of a loop starved in between.
    fake = FakeExoskeleton()
    node = ExoNode(session, fake, ExoNodeConfig("d1", planner_timeout=0.1))
    try:

        def beat(seq):
            hb = s.HeartbeatWire(v=s.SCHEMA_VERSION, device="d1", node="planner", boot="b",
                                 seq=seq, wall=time.time(), t=0.0, mode="planning",
                                 faults=0)  # fmt: skip
            node._on_planner_hb(CODEC.dumps(hb))

        beat(1)
        node.step()
        node.submit_command("start")
        node.step()
        fake.command("start")  # walking (the fake needs no plan)
        node.step()
        assert node.faults == 0
        time.sleep(0.3)  # the planner is silent for 300 ms and so is the loop
        beat(2)  # it beats again before the loop's next tick
        node.step()
        assert node.faults & Fault.PLANNER_LOST
        assert node.counters.get("planner_hb_lapsed") == 1
        node.step()
        assert fake.mode == "stopping" or fake.mode == "standing"  # a controlled stop
    finally:
        node.close()
