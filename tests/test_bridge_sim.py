"""The real simulated exoskeleton and planner as separate processes over Zenoh (slow).

Each case walks the MuJoCo exoskeleton in real time (``ddpc sim`` paced to the wall clock) and
reads the device's JSON report at exit (walk metrics, counters, modes seen).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridge.session import free_port
from core.types import Fault

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


class Pair:
    """``ddpc sim`` and ``ddpc planner`` processes on one loopback port."""

    def __init__(self, tmp: Path, tls: Path):
        self.port, self.tmp, self.procs, self.tls = free_port(), tmp, [], tls
        self.device_id = f"s{self.port}"

    def spawn(self, node: str, *extra: str, report: str | None = None) -> subprocess.Popen:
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
        if node == "sim":
            # the in-process references (SimulatedExoskeleton's default) run the ideal plant: the
            # transport is under test here, not the realism (the CLI's default plant is realistic)
            cmd += ["--plant", "ideal"]
        if report:
            cmd += ["--report", str(self.tmp / report)]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        p = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        self.procs.append(p)
        return p

    def report(self, name: str) -> dict:
        return json.loads((self.tmp / name).read_text())

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            if p.stderr:
                p.stderr.close()


@pytest.fixture
def pair(tmp_path, tls_dir):
    p = Pair(tmp_path, tls_dir)
    yield p
    p.close()


def _in_process(duration: float = 11.0, planner=None, observe=None) -> dict:
    from sim.exoskeleton import SimulatedExoskeleton
    from sim.walk_session import SessionConfig, walk_session

    exo = SimulatedExoskeleton("default")
    return walk_session(exo, SessionConfig(duration=duration), planner, observe).as_dict()


def _assert_same_walk(bridge: dict, ref: dict, cop_tol: float = 0.003) -> None:
    """Both walk the full run with the same steps and metrics within the transport's noise.

    Tolerances: step length 3 mm, mean CoP offset ``cop_tol`` [m], cumulative tracking error
    15 % (relative).
    """
    for m in (bridge, ref):
        assert m["fell"] is False and m["time_walked"] >= ref["duration"] - 0.01, (bridge, ref)
    assert bridge["steps"] == ref["steps"], (bridge, ref)
    assert bridge["step_length_mean"] == pytest.approx(ref["step_length_mean"], abs=0.003)
    assert bridge["cop_offset_mean"] == pytest.approx(ref["cop_offset_mean"], abs=cop_tol)
    assert bridge["tracking_error"] == pytest.approx(ref["tracking_error"], rel=0.15)


def test_standalone_sim_over_bridge_walks_like_in_process(pair):
    dev = pair.spawn("sim", "--standalone", "--autostart", "--duration", "11", report="d.json")
    assert dev.wait(timeout=60) == 0, dev.stderr.read()
    rep = pair.report("d.json")
    assert rep["mode"] == "walking" and rep["faults"] == 0
    assert rep["counters"]["state_tx"] >= 11000
    _assert_same_walk(rep["metrics"], _in_process())


DDPC = ("--controller", "ddpc", "--online")
"""DDPC with the paper's online G (5 s on the nominal gait while collecting, then G from the
last T=250 samples, rebuilt every 1.5 s): no G file needed."""
PLANNER = ("--controller", "nominal")
"""Planner of the fault cases: nominal segments through the same arming, staleness and
heartbeat rules, so the cases test the bridge, not the planners' tuning."""
PLANNER_TIMEOUT = 1.0
"""Planner heartbeat timeout of these cases [s]: 1 s rather than the 0.1 s default, because a
loaded 2-core CI machine starves a process for hundreds of ms (470 ms gaps seen at a load
average of 8) and a false PLANNER_LOST would stop the walk. It is longer than a plan's horizon
(0.4 s), so a killed planner shows the whole ladder (last segment, nominal, stand); detection
at 0.1 s is tested with the stand-in nodes in-process. Failures report the measured gaps."""
TIMEOUT = ("--planner-timeout", str(PLANNER_TIMEOUT))


def _gaps(rep: dict) -> str:
    """The measured liveness figures of a device report, for assertion messages."""
    return (
        f"planner heartbeat max gap {rep['planner_hb_max_gap_s'] * 1e3:.0f} ms, device tick max "
        f"{rep['tick_max_s'] * 1e3:.0f} ms, {rep['tick_overruns']} overruns, faults "
        f"0x{rep['faults']:x}, rungs {rep['rungs'][-6:]}, counters {rep['counters']}"
    )


def _observer(pair: Pair):
    from bridge.client import BridgeClient
    from bridge.credentials import CertificateFolder
    from bridge.session import connector, open_session

    operator = CertificateFolder(pair.tls).identity("operator", create=False)
    sess = open_session(connector(pair.port, operator, mode="client"), wait=90.0)
    return sess, BridgeClient(sess, pair.device_id)


def _first_start(client, timeout: float = 30.0):
    """The first start: the observer can hear the planner before the device does (the device
    refuses with "no planner heartbeat" until then, a race seen under load), so the start is
    retried on that refusal only; any other answer is returned as it is."""
    end = time.monotonic() + timeout
    while True:
        res = client.send("start", timeout=5)
        if res.ok or "no planner heartbeat" not in res.message or time.monotonic() > end:
            return res
        time.sleep(0.1)


def _wait(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def _walk_pair(pair: Pair, *planner_extra: str, duration: float = 11.0, planner=PLANNER) -> dict:
    pair.spawn("planner", *planner, *planner_extra)
    dev = pair.spawn("sim", "--autostart", "--duration", str(duration), *TIMEOUT, report="d.json")
    assert dev.wait(timeout=duration + 60) == 0, dev.stderr.read()
    return pair.report("d.json")


DDPC_COP_TOL = 0.006
"""CoP-offset tolerance of the two-process DDPC walk [m]: DDPC plans the CoP, and its plans
reach the device one transport delay late (stamped, re-sampled), so the mean CoP offset moves
by a few mm (measured at 54ee62e: 40.8 and 40.3 mm over Zenoh vs 38.9 mm in-process; 43.4 vs
39.4 mm before the plans were shifted by the measured-minus-model CoM offset, c34e148)."""


@pytest.mark.parametrize("controller", ["nominal", "ddpc"])
def test_two_processes_walk_like_in_process(pair, controller):
    """The same planner through Zenoh (late by the transport, stamped) as in-process.

    Both walk the full 11 s with no fault latched (no lost or only-stale plans) and the metrics
    agree within :func:`_assert_same_walk`'s tolerances (DDPC: CoP offset within
    :data:`DDPC_COP_TOL`).
    """
    from bridge.planner_adapter import build_planner

    flags = DDPC if controller == "ddpc" else PLANNER
    rep = _walk_pair(pair, planner=flags)
    planner = build_planner(controller, online=controller == "ddpc")
    ddpc = controller == "ddpc"  # in-process too, the planner observes every tick
    ref = _in_process(planner=planner.plan if ddpc else None,
                      observe=planner.observe if ddpc else None)
    assert rep["counters"]["plan_accepted"] > 1000, _gaps(rep)  # ~1100 plans in 11 s at 100 Hz
    assert rep["faults"] == 0, _gaps(rep)
    _assert_same_walk(rep["metrics"], ref, DDPC_COP_TOL if controller == "ddpc" else 0.003)


@pytest.mark.parametrize(
    "extra", [("--delay", "0.03"), ("--drop", "0.2", "--seed", "3")], ids=["delay30ms", "drop20pct"]
)
def test_walks_with_late_or_lost_plans(pair, extra):
    rep = _walk_pair(pair, *extra)
    m, c = rep["metrics"], rep["counters"]
    assert not m["fell"] and m["time_walked"] >= 10.9 and rep["faults"] == 0, _gaps(rep)
    assert rep["mode"] == "walking" and rep["rung"] in ("plan", "last")
    if "--drop" in extra:
        assert c["plan_seq_gap"] > 100  # about 20 % of 1100 plans never arrived
    else:
        assert c["plan_accepted"] > 1000


def test_malformed_bursts_while_walking_are_counted(pair):
    import msgspec
    import numpy as np

    from bridge.codec import MsgpackCodec
    from bridge.credentials import CertificateFolder
    from bridge.keys import DeviceKeys
    from bridge.session import connector, open_session
    from core.types import PlanSegment

    pair.spawn("planner", *PLANNER)
    dev = pair.spawn("sim", "--autostart", "--duration", "8", *TIMEOUT, report="d.json")
    sess, client = _observer(pair)
    # plans as the planner (the access policy lets only its certificate publish them); the
    # operator's copies of the plan burst are dropped by the device's access control unread
    planner = CertificateFolder(pair.tls).identity("planner", create=False)
    psess = open_session(connector(pair.port, planner, mode="client"), wait=90.0)
    try:
        assert _wait(lambda: client.latest_state() and client.latest_state().mode == "walking", 30)
        keys, codec = DeviceKeys(pair.device_id), MsgpackCodec()
        seg = PlanSegment(
            t0=0.0, dt=0.02, eta=np.zeros((20, 6)), mu=np.zeros((20, 4)), source="ddpc"
        )
        good = msgspec.msgpack.decode(codec.encode_plan(seg, pair.device_id, "x", 0.0))
        burst = [
            b"\x93",
            b"garbage" * 9,
            msgspec.msgpack.encode({**good, "v": 7}),
            msgspec.msgpack.encode({**good, "mu": np.full(80, np.nan).tobytes()}),
        ]
        for _ in range(3):
            for _ in range(25):
                for b in burst:
                    psess.put(keys.plan, b)
                    sess.put(keys.plan, b)
                    sess.put(keys.cmd, b)
            time.sleep(0.5)
    finally:
        client.close()
        sess.close()
        psess.close()
    assert dev.wait(timeout=60) == 0
    rep = pair.report("d.json")
    c = rep["counters"]
    assert c["plan_drop_malformed"] == 150 and c["plan_drop_version"] == 75
    assert c["plan_drop_nonfinite"] == 75 and c["cmd_drop_malformed"] == 225
    assert not rep["metrics"]["fell"] and rep["mode"] == "walking", _gaps(rep)
    assert rep["faults"] == Fault.NONFINITE, _gaps(rep)  # informational latch, walking went on


def test_planner_killed_mid_walk_stands_and_restart_needs_reset(pair):
    pl = pair.spawn("planner", *PLANNER)
    dev = pair.spawn("sim", *TIMEOUT, report="d.json")
    sess, client = _observer(pair)
    try:
        assert _wait(lambda: client.peer("planner").alive and client.latest_state(), 30)
        assert _first_start(client).ok
        assert _wait(lambda: client.latest_state().step_index >= 4, 40)
        assert client.latest_state().faults == 0, client.status("device").info
        pl.kill()  # no goodbye: its heartbeats just stop
        assert _wait(lambda: client.latest_state().faults & Fault.PLANNER_LOST, 3 + PLANNER_TIMEOUT)
        assert _wait(lambda: client.latest_state().mode == "standing", 10)
        st = client.latest_state()
        # STALE_PLAN too: the last segment ran out (nominal) before the loss was declared
        assert st.faults == Fault.PLANNER_LOST | Fault.STALE_PLAN and st.com[2] > 0.7  # upright
        pair.spawn("planner", *PLANNER)
        assert _wait(lambda: client.peer("planner").alive, 30)
        time.sleep(1.0)
        assert client.latest_state().mode == "standing"
        refused = client.send("start", timeout=5)
        assert refused.acked and not refused.ok and "reset" in refused.message
        assert client.send("reset", timeout=5).ok
        assert client.send("start", timeout=5).ok
        assert _wait(lambda: client.latest_state().mode == "walking", 10)
        time.sleep(2.0)
        assert client.latest_state().mode == "walking" and client.latest_state().faults == 0
    finally:
        client.close()
        sess.close()
    dev.send_signal(signal.SIGINT)
    assert dev.wait(timeout=5) == 0
    rep = pair.report("d.json")
    assert rep["counters"]["planner_lost"] == 1 and not rep["metrics"]["fell"], _gaps(rep)
    assert {"walking", "stopping", "standing"} <= set(rep["modes_seen"])
    assert rep["planner_lost_age_s"] >= PLANNER_TIMEOUT
    rungs = [r for _, r, _ in rep["rungs"]]
    stand = rungs.index("stand")  # the kill; then the reset (nominal) and the new walk
    assert rungs[stand - 2 : stand + 1] == ["last", "nominal", "stand"], _gaps(rep)
    (t_last, _, _), (t_nominal, _, t_end), (t_stand, _, _) = rep["rungs"][stand - 2 : stand + 1]
    # the last segment is tracked to its end, then the nominal reference until the timeout
    assert t_last < t_end < t_nominal <= t_end + 0.0011, _gaps(rep)  # the first tick past it
    assert t_stand - t_nominal < PLANNER_TIMEOUT, _gaps(rep)


def _why_no_plan(client, t_fall: float) -> str:
    """What the device and the planner report when no plan came (a failing case's message)."""
    p, st = client.latest_plan(), client.latest_state()
    ps, ds = client.status("planner"), client.status("device")
    return (f"fell at {t_fall:.2f} s; now t={st.t:.2f} mode={st.mode} step={st.step_index} "
            f"faults={st.faults:#x}; latest plan {p.source} t0={p.t0:.2f}; planner "
            f"{ps.info if ps else None} {ps.counters if ps else None}; device "
            f"{ds.counters if ds else None}")


def test_ddpc_planner_walks_again_after_a_fall_and_reset(pair):
    """Why (issue 12): "Reset after a fall restarts device time at 0 while seq continues: the
    running DDPC planner's plans are all rejected as future ..., the device says armed and
    never walks". Device time now runs on through the reset, so the same planner process
    (DDPC with the online G) drives the second walk."""
    pair.spawn("planner", *DDPC)
    dev = pair.spawn("sim", *TIMEOUT, report="d.json")
    sess, client = _observer(pair)
    try:
        assert _wait(lambda: client.peer("planner").alive and client.latest_state(), 60)
        assert _first_start(client).ok
        # the online G: 5 s of nominal walking collected, then DDPC plans
        assert _wait(lambda: (p := client.latest_plan()) is not None and p.source == "ddpc", 120)
        push = client.send("push", value=300.0, duration=1.5, direction=(0.0, 1.0, 0.0))
        assert push.ok, push.message
        assert _wait(lambda: client.latest_state().mode == "fallen", 60)
        t_fall = client.latest_state().t
        assert _wait(lambda: client.send("reset", timeout=5).ok, 30)
        assert client.send("start", timeout=5).ok
        assert _wait(lambda: client.latest_state().mode == "walking", 30), client.status("device")
        after = client.status("device").counters.get("plan_accepted", 0)
        seen: list[tuple[float, str, int, str]] = []  # (t, mode, step, plan source) changes

        def replanned() -> bool:
            p, st = client.latest_plan(), client.latest_state()
            now = (st.mode, st.step_index, p.source)
            if not seen or seen[-1][1:] != now:
                seen.append((round(st.t, 3), *now))
            return p.source == "ddpc" and p.t0 > t_fall

        assert _wait(replanned, 120), (_why_no_plan(client, t_fall), seen[:40])
        assert _wait(lambda: client.status("device").counters["plan_accepted"] > after + 100, 120)
        st = client.latest_state()
        assert st.t > t_fall and st.mode == "walking" and not st.faults & Fault.FALL
    finally:
        client.close()
        sess.close()
    dev.send_signal(signal.SIGINT)
    assert dev.wait(timeout=10) == 0
    c = pair.report("d.json")["counters"]
    assert c.get("plan_rejected_future", 0) == 0, c
