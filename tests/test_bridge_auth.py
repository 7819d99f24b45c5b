"""Authenticated bridge: an anonymous peer on loopback can neither read nor drive the device,
and an authenticated node can publish only what its role may (bridge.access)."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bridge import schema as s
from bridge.access import policy
from bridge.client import BridgeClient
from bridge.codec import MsgpackCodec
from bridge.credentials import CertificateFolder
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.keys import NODE_PLANNER, DeviceKeys
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import connector, free_port, listener, open_session
from bridge.testing import FakeExoskeleton, FakePlanner
from core.types import Fault, PlanSegment
from tests.waiting import wait_until

ROOT = Path(__file__).resolve().parents[1]
START = 60.0
"""Wall time allowed for a node process to come up [s] (loaded 2-core machine)."""
CODEC = MsgpackCodec()


def start_cmd(device: str, cid: int, kind: str = "start") -> bytes:
    return CODEC.dumps(s.CommandWire(v=s.SCHEMA_VERSION, device=device, id=cid, kind=kind))


def plan_for(device: str, t: float, seq: int) -> bytes:
    seg = PlanSegment(
        t0=t, dt=0.02, eta=np.zeros((20, 6)), mu=np.zeros((20, 4)), source="ddpc", seq=seq, stamp=t
    )
    return CODEC.encode_plan(seg, device, "forged0boot00", 0.0)


def planner_heartbeat(device: str, seq: int) -> bytes:
    wire = s.HeartbeatWire(
        v=s.SCHEMA_VERSION, device=device, node=NODE_PLANNER, boot="forged0boot00", seq=seq,
        wall=time.time(), t=0.0, mode="planning", faults=0,
    )  # fmt: skip
    return CODEC.dumps(wire)


def _raw_session(connect: str, tls: dict | None) -> zenoh.Session:
    """A session built by hand, as an outsider would: no bridge code, no ACL."""
    zc = zenoh.Config()
    zc.insert_json5("mode", '"peer"')
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("listen/endpoints", "[]")
    zc.insert_json5("connect/endpoints", json.dumps([connect]))
    if tls is not None:
        zc.insert_json5("transport/link/tls", json.dumps(tls))
    return zenoh.open(zc)


def _outsiders(port: int, tls_dir: Path, rogue_dir: Path) -> dict[str, zenoh.Session]:
    """Sessions without this folder's keys: plain TCP, TLS without a client certificate, and
    TLS with a certificate from another CA that claims the operator's common name."""
    ca = str(CertificateFolder(tls_dir).ca)
    rogue = CertificateFolder(rogue_dir).identity("operator")
    return {
        "plain tcp": _raw_session(f"tcp/127.0.0.1:{port}", None),
        "tls, no client cert": _raw_session(
            f"tls/127.0.0.1:{port}", {"root_ca_certificate": ca}
        ),
        "tls, foreign CA": _raw_session(
            f"tls/127.0.0.1:{port}",
            {
                "root_ca_certificate": ca,
                "connect_private_key": str(rogue.key),
                "connect_certificate": str(rogue.cert),
            },
        ),
    }


def test_anonymous_peers_can_neither_read_the_state_nor_drive_the_device(tls_dir, tmp_path):
    """``ddpc sim`` with its default security, started standalone (a start walks at once)."""
    port, dev_id = free_port(), f"a{os.getpid()}"
    cmd = [sys.executable, "-m", "ddpc", "sim", "--fake", "--standalone", "--port", str(port),
           "--device-id", dev_id, "--tls-dir", str(tls_dir)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    dev = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    keys = DeviceKeys(dev_id)
    seen: dict[str, int] = {}
    outsiders: dict[str, zenoh.Session] = {}
    op = None
    try:
        operator = CertificateFolder(tls_dir).identity("operator", create=False)
        op = open_session(connector(port, operator, mode="client"), wait=START)
        client = BridgeClient(op, dev_id)
        assert wait_until(lambda: client.latest_state() is not None, START)
        outsiders = _outsiders(port, tls_dir, tmp_path / "rogue")
        for name, sess in outsiders.items():
            seen[name] = 0

            def count(sample, name=name):
                seen[name] += 1

            # what the device publishes (an outsider's own puts loop back to its own session)
            for key in (keys.state, keys.ack, keys.all_status, keys.heartbeat("device")):
                sess.declare_subscriber(key, count)
        time.sleep(1.0)  # let each outsider try its handshake
        t = client.latest_state().t
        for i in range(100):
            for sess in outsiders.values():
                sess.put(keys.cmd, start_cmd(dev_id, 1000 + i))
                sess.put(keys.lane, start_cmd(dev_id, 3000 + i, "estop"))
                sess.put(keys.plan, plan_for(dev_id, t, i + 1))
                sess.put(keys.heartbeat(NODE_PLANNER), planner_heartbeat(dev_id, i + 1))
            time.sleep(0.01)
        time.sleep(1.0)
        states_seen = len(client.drain_states())
        st, status = client.latest_state(), client.status("device")
        counters = status.counters
        assert seen == dict.fromkeys(outsiders, 0), seen  # nothing read
        assert states_seen > 100  # ... while the operator reads the stream
        assert st.mode == "idle" and not st.q.any(), st  # nothing moved it (joints at rest)
        assert st.faults == 0, hex(st.faults)  # no e-stop latched
        touched = {k: v for k, v in counters.items() if k.startswith(("cmd", "plan", "lane"))}
        assert touched == {}, touched  # nothing reached its decoders
        # the control: the operator's own start walks it, so a start that got through would
        res = client.send("start", timeout=5.0)
        assert res.ok, res.message
        assert wait_until(lambda: client.latest_state().mode == "walking")
        client.close()
    finally:
        for sess in outsiders.values():
            sess.close()
        if op is not None:
            op.close()
        dev.terminate()
        dev.wait(timeout=10)
        dev.stderr.close()


class Rig:
    """A device node (device identity) with an operator and a planner session beside it."""

    def __init__(self, tls_dir: Path) -> None:
        folder = CertificateFolder(tls_dir)
        port = free_port()
        self.dev_s = open_session(listener(port, folder.identity("device", create=False)))
        self.fake = FakeExoskeleton()
        self.node = ExoNode(self.dev_s, self.fake, ExoNodeConfig("w1", planner_timeout=1.0))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.node.run, args=(self.stop,), daemon=True)
        self.thread.start()
        self.op_s = open_session(connector(port, folder.identity("operator")), wait=10.0)
        self.pl_s = open_session(connector(port, folder.identity("planner")), wait=10.0)
        self.client = BridgeClient(self.op_s, "w1")
        self.keys = DeviceKeys("w1")

    def close(self) -> None:
        self.client.close()
        self.stop.set()
        self.thread.join(2.0)
        self.node.close()
        for sess in (self.pl_s, self.op_s, self.dev_s):
            sess.close()


@pytest.fixture
def rig(tls_dir):
    r = Rig(tls_dir)
    yield r
    r.close()


def test_operator_identity_cannot_plan_nor_beat_for_the_planner(rig):
    assert wait_until(lambda: rig.client.latest_state() is not None)
    t = rig.client.latest_state().t
    for i in range(50):
        rig.op_s.put(rig.keys.heartbeat(NODE_PLANNER), planner_heartbeat("w1", i + 1))
        rig.op_s.put(rig.keys.plan, plan_for("w1", t, i + 1))
    # an acked ping on the same link proves the puts before it were delivered to the device
    assert rig.client.send("ping").ok
    c = rig.node.counters.snapshot()
    assert c.get("plan_rx", 0) == 0 and c.get("planner_hb_rx", 0) == 0, c
    assert rig.fake.plans == []
    assert not rig.node.planner.state(time.monotonic()).alive
    # the control: the planner identity's heartbeats and plans are accepted
    pl = PlannerNode(rig.pl_s, FakePlanner(), PlannerNodeConfig("w1"))
    pl.start()
    try:
        assert wait_until(lambda: rig.node.planner.state(time.monotonic()).alive)
        assert rig.client.send("start").ok
        assert wait_until(lambda: len(rig.fake.plans) > 0)
        assert rig.node.counters.get("plan_rx") > 0
    finally:
        pl.stop()


def test_only_the_operator_reaches_the_estop_lane(rig):
    """The E-STOP/stop lane key (``exo/ID/estop``) is the operator's alone."""
    got = []
    sub = rig.dev_s.declare_subscriber("exo/w1/estop", lambda smp: got.append(
        smp.payload.to_bytes()))  # fmt: skip
    try:
        # the operator's puts arrive once the subscription has reached its session
        assert wait_until(lambda: rig.op_s.put("exo/w1/estop", b"operator") or got)
        for _ in range(20):
            rig.pl_s.put("exo/w1/estop", b"planner")
        # the planner's subscription state is the same; its link is FIFO: a planner plan
        # published after its lane puts is seen by the device after them
        pl = PlannerNode(rig.pl_s, FakePlanner(), PlannerNodeConfig("w1"))
        pl.start()
        try:
            assert wait_until(lambda: rig.node.counters.get("plan_rx") > 0)
        finally:
            pl.stop()
        assert set(got) == {b"operator"}, got
    finally:
        sub.undeclare()


def test_only_the_operator_can_estop_the_device(rig):
    """The device node's lane: the planner's identity (which could have a reason to stop the
    device, but the policy gives it none: a lost or failing planner is the device's staleness
    ladder's business) can neither e-stop nor stop it, on the lane or the command key; the
    operator's e-stop latches and is acknowledged."""
    assert wait_until(lambda: rig.client.latest_state() is not None)
    pl = PlannerNode(rig.pl_s, FakePlanner(), PlannerNodeConfig("w1"))
    pl.start()
    try:
        assert wait_until(lambda: rig.node.planner.state(time.monotonic()).alive)
        assert rig.client.send("start").ok
        assert wait_until(lambda: rig.fake.mode == "walking")
        for i in range(20):
            rig.pl_s.put(rig.keys.lane, start_cmd("w1", 7000 + i, "estop"))
            rig.pl_s.put(rig.keys.lane, start_cmd("w1", 7100 + i, "stop"))
            rig.pl_s.put(rig.keys.cmd, start_cmd("w1", 7200 + i, "estop"))
        # plans the planner publishes after its lane puts reach the device after them (FIFO)
        n = rig.node.counters.get("plan_rx")
        assert wait_until(lambda: rig.node.counters.get("plan_rx") > n + 5)
        c = rig.node.counters.snapshot()
        assert c.get("lane_rx", 0) == 0 and c.get("cmd_rx", 0) == 1, c  # the operator's start
        assert not rig.node.faults & Fault.ESTOP and rig.fake.mode == "walking"
        assert [k for k, _ in rig.fake.commands] == ["start"], rig.fake.commands
        res = rig.client.estop(timeout=5.0)  # the control: the operator's e-stop
        assert res.acked and res.ok, res.message
        assert rig.node.faults & Fault.ESTOP
        assert wait_until(lambda: rig.client.latest_state().faults & Fault.ESTOP)
        assert rig.node.counters.get("lane_rx") == 1
    finally:
        pl.stop()


def test_planner_identity_cannot_command_the_device(rig):
    assert wait_until(lambda: rig.client.latest_state() is not None)
    pl = PlannerNode(rig.pl_s, FakePlanner(), PlannerNodeConfig("w1"))
    pl.start()
    try:
        assert wait_until(lambda: rig.node.planner.state(time.monotonic()).alive)
        for i in range(50):
            rig.pl_s.put(rig.keys.cmd, start_cmd("w1", 5000 + i))
        # plans the planner published after its forged commands arrive first-in first-out
        n = rig.node.counters.get("plan_rx")
        assert wait_until(lambda: rig.node.counters.get("plan_rx") > n + 5)
        assert rig.node.counters.get("cmd_rx") == 0
        assert rig.fake.commands == [] and rig.fake.mode == "idle"
        assert rig.client.send("start").ok  # the operator's start walks it
        assert wait_until(lambda: rig.fake.mode == "walking")
    finally:
        pl.stop()


def _through_router(tls_dir: Path, trust: tuple[str, ...]) -> dict:
    """Device, planner and operator clients of a router (a Python session in zenohd's router
    mode, router certificate, the policy trusting itself as forwarder); what got through."""
    from bridge.session import SessionConfig, build_config

    folder = CertificateFolder(tls_dir)
    port = free_port()
    zc = build_config(listener(port, folder.identity("router")))
    zc.insert_json5("mode", '"router"')
    zc.insert_json5("access_control", json.dumps(policy(forwarders=("router.exo-ddpc",))))
    router = zenoh.open(zc)
    got: dict = {"plan": [], "state": 0}

    def on_plan(smp):
        got["plan"].append(smp.payload.to_bytes())

    def on_state(smp):
        got["state"] += 1

    sessions = []
    try:
        for role in ("device", "planner", "operator"):
            cfg = SessionConfig(mode="client", connect=(f"tls/127.0.0.1:{port}",),
                                identity=folder.identity(role), forwarders=trust)  # fmt: skip
            sessions.append(open_session(cfg, wait=10.0))
        dev, pl, op = sessions
        dev.declare_subscriber("exo/r/plan", on_plan)
        op.declare_subscriber("exo/r/state", on_state)
        time.sleep(1.0)
        for _ in range(20):
            pl.put("exo/r/plan", b"planner")
            op.put("exo/r/plan", b"operator")
            dev.put("exo/r/state", b"s")
            time.sleep(0.01)
        n = 20 if trust else 0
        wait_until(lambda: got["state"] >= n and len(got["plan"]) >= n, 5.0)
        time.sleep(0.3)
    finally:
        for sess in sessions:
            sess.close()
        router.close()
    return got


def test_a_router_that_the_nodes_trust_forwards_and_enforces_the_policy(tls_dir):
    got = _through_router(tls_dir, ("router.exo-ddpc",))
    assert got == {"plan": [b"planner"] * 20, "state": 20}  # the operator's plans stopped


def test_a_router_that_the_nodes_do_not_trust_gets_nothing_through(tls_dir):
    assert _through_router(tls_dir, ()) == {"plan": [], "state": 0}  # fails closed
