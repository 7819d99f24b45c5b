"""The two nodes as separate processes (stand-in backends): shutdown, planner loss and restart,
fault injection. The physics versions live in test_bridge_sim.py (slow). Every session here is
authenticated (mutual TLS with the test run's credentials, the role access policy on)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridge.client import BridgeClient
from bridge.credentials import CertificateFolder
from bridge.session import connector, free_port, open_session
from core.types import Fault
from tests.waiting import wait_until

ROOT = Path(__file__).resolve().parents[1]
PLANNER_TIMEOUT = 1.0
"""Planner heartbeat timeout of the device processes here [s]. A loaded 2-core CI machine
starves a process for hundreds of ms (470 ms seen at a load average of 8), so 1 s keeps the
walking cases free of false PLANNER_LOST; it is also longer than a plan's horizon (0.38 s), so
a killed planner shows the whole ladder: last segment, nominal, stand. Detection at the 0.1 s
default is tested in-process (test_bridge_nodes.py). Failures report the measured gaps."""
TIMEOUT = ("--planner-timeout", str(PLANNER_TIMEOUT))
START = 60.0
"""Wall time allowed for a node process to come up [s] (imports and the TLS handshakes take
over 10 s at a load average of 20 on 2 cores)."""


class Procs:
    """Spawns ddpc nodes on one loopback port and kills whatever is left at the end."""

    def __init__(self, port: int, device_id: str, tls: Path):
        self.port, self.device_id, self.procs, self.tls = port, device_id, [], tls

    def spawn(self, node: str, *extra: str) -> subprocess.Popen:
        cmd = [
            sys.executable,
            "-m",
            "ddpc",
            node,
            "--port",
            str(self.port),
            "--device-id",
            self.device_id,
            "--tls-dir",
            str(self.tls),
            *extra,
        ]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        p = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        self.procs.append(p)
        return p

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=5)
            if p.stderr:
                p.stderr.close()


class Net:
    """The processes plus an observing client (opened once the device listens)."""

    def __init__(self, tls: Path):
        self.port, self.tls = free_port(), tls
        self.procs = Procs(self.port, f"t{self.port}", tls)
        self.sess = self.client = None

    def spawn(self, node, *extra):
        p = self.procs.spawn(node, *extra)
        if node == "sim" and self.client is None:
            # an observer connects as a client: the device's peer brokers the planner to it
            operator = CertificateFolder(self.tls).identity("operator", create=False)
            self.sess = open_session(connector(self.port, operator, mode="client"), wait=START)
            self.client = BridgeClient(self.sess, self.procs.device_id)
        return p

    def close(self):
        if self.client is not None:
            self.client.close()
            self.sess.close()
        self.procs.close()


@pytest.fixture
def net(tls_dir):
    n = Net(tls_dir)
    yield n
    n.close()


def stop_within(p: subprocess.Popen, sig: int, limit: float = 2.0) -> float:
    t0 = time.monotonic()
    p.send_signal(sig)
    p.wait(timeout=10)
    took = time.monotonic() - t0
    assert p.returncode == 0, p.stderr.read()
    assert took < limit, f"shutdown took {took:.2f} s"
    return took


def alive(client, node):
    return client.peer(node).alive


def followed(client) -> bool:
    """The planner is alive as the client hears it *and* the device has heard it (its status
    names the planner's boot): the device's process may lag the client's by many ms under
    load, and a start before its first planner heartbeat is refused."""
    dev, peer = client.status("device"), client.peer("planner")
    return peer.alive and dev is not None and dev.info.get("planner") == peer.boot


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_exit_cleanly_within_2_s(net, sig):
    procs = net
    sim = procs.spawn("sim", "--fake", *TIMEOUT)
    client = net.client
    pl = procs.spawn("planner", "--fake")
    assert wait_until(lambda: alive(client, "device") and followed(client), START)
    assert client.send("start").ok
    assert wait_until(lambda: client.latest_state() and client.latest_state().mode == "walking")
    stop_within(pl, sig)
    stop_within(sim, sig)


def gaps(client) -> str:
    """The device's measured planner heartbeat gaps, for assertion messages."""
    dev = client.status("device")
    info = dev.info if dev is not None else {}
    return f"device says: planner heartbeat max gap {info.get('planner_hb_max_gap_ms')} ms"


def rung_counts(client) -> dict[str, int]:
    c = client.status("device").counters
    return {r: c.get(f"rung_to_{r}", 0) for r in ("plan", "last", "nominal", "stand")}


def test_killed_planner_walks_down_the_ladder_and_a_restart_needs_reset(net):
    procs = net
    procs.spawn("sim", "--fake", *TIMEOUT)
    client = net.client
    pl = procs.spawn("planner", "--fake")
    assert wait_until(lambda: followed(client), START)
    assert client.send("start").ok
    assert wait_until(lambda: client.latest_state().mode == "walking")
    time.sleep(0.5)
    assert client.latest_state().faults == 0, gaps(client)
    before = rung_counts(client)
    assert before["stand"] == 0 and before["nominal"] <= 1, (before, gaps(client))
    pl.kill()  # no clean shutdown: heartbeats just stop
    assert wait_until(lambda: client.latest_state().faults & Fault.PLANNER_LOST, 5.0)
    assert wait_until(lambda: client.latest_state().mode == "standing", 2.0)
    # the ladder: the last segment ran out (nominal, STALE_PLAN) before the loss (stand)
    assert wait_until(lambda: rung_counts(client)["stand"] == 1, 1.0)
    after = rung_counts(client)
    assert after["nominal"] == before["nominal"] + 1 and after["last"] > before["last"], after
    assert client.latest_state().faults == Fault.PLANNER_LOST | Fault.STALE_PLAN
    procs.spawn("planner", "--fake")
    assert wait_until(lambda: followed(client), START)
    assert wait_until(lambda: client.status("device").counters.get("plan_rejected_latched", 0) > 10)
    assert client.latest_state().mode == "standing"
    assert not client.send("start").ok
    assert client.send("reset").ok and client.send("start").ok
    assert wait_until(lambda: client.latest_state().mode == "walking")
    assert client.latest_state().faults == 0


def test_dropped_plans_match_the_seeded_draw(net):
    import random

    net.spawn("sim", "--fake", *TIMEOUT)
    client = net.client
    net.spawn("planner", "--fake", "--drop", "0.2", "--seed", "5")
    assert wait_until(lambda: followed(client), START)
    assert client.send("start").ok
    assert wait_until(lambda: client.latest_state().mode == "walking")
    time.sleep(1.0)
    st, dev = client.latest_state(), client.status("device")
    assert st.mode == "walking" and st.faults == 0, (dev.info, dev.counters, gaps(client))
    pc = client.status("planner").counters
    n, dropped = pc["plan_solved"], pc["plan_dropped_injected"]

    def expected(k):
        rng = random.Random(5)
        return sum(rng.random() < 0.2 for _ in range(k))

    assert dropped in (expected(n), expected(n - 1)), (n, dropped)
    assert dev.counters["plan_seq_gap"] > 0 and dev.counters["plan_accepted"] > 0


def test_delayed_plans_arrive_30_ms_after_their_state(net):
    import zenoh

    from bridge.codec import MsgpackCodec
    from bridge.keys import DeviceKeys

    net.spawn("sim", "--fake", *TIMEOUT)
    client = net.client
    net.spawn("planner", "--fake", "--delay", "0.03")
    assert wait_until(lambda: followed(client), START)
    keys, codec = DeviceKeys(net.procs.device_id), MsgpackCodec()
    seen_state, lags = {}, []

    def on_state(sample: zenoh.Sample) -> None:
        seen_state[codec.decode_state(sample.payload.to_bytes()).t] = time.perf_counter()

    def on_plan(sample: zenoh.Sample) -> None:
        stamp = codec.decode_plan(sample.payload.to_bytes()).segment.stamp
        if stamp in seen_state:
            lags.append(time.perf_counter() - seen_state[stamp])

    subs = [
        net.sess.declare_subscriber(keys.state, on_state),
        net.sess.declare_subscriber(keys.plan, on_plan),
    ]
    try:
        assert client.send("start").ok
        assert wait_until(lambda: len(lags) >= 50)
    finally:
        for sub in subs:
            sub.undeclare()
    lag = sorted(lags)[len(lags) // 2]
    assert 0.030 <= lag < 0.1, lag  # the injected delay plus transport, seen by a third node
    st = client.latest_state()
    assert st.mode == "walking" and st.faults == 0, gaps(client)  # 30 ms late plans serve


def test_conformance_cli_against_a_device_process(net):
    net.spawn("sim", "--fake", *TIMEOUT)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "bridge.conformance",
            "--device-id",
            net.procs.device_id,
            "--connect",
            f"tls/127.0.0.1:{net.port}",
            "--tls-dir",
            str(net.tls),
            "--window",
            "1.0",
            "--max-heartbeat-gap",  # the CLI plumbing; the 0.1 s rule is tested in-process
            str(PLANNER_TIMEOUT),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("[PASS]") == 11
