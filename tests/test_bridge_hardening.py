"""Regression tests of the hardened device and planner nodes (issue 12, "Why" list).

Each case reproduces one probe of the issue against a node on an in-process Zenoh session: the
attacker publishes with ``session.put`` only (what any process on the network can do), the
device node is stepped by hand where the order of events matters (no timing races).
"""

import threading
import time
import tracemalloc

import numpy as np
import pytest

from bridge import schema as s
from bridge.client import BridgeClient
from bridge.codec import MsgpackCodec
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.keys import DeviceKeys
from bridge.limits import MAX_MESSAGE_BYTES
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import connector, free_port, listener, open_session
from bridge.testing import FakeExoskeleton, FakePlanner
from core.types import Fault, PlanSegment
from tests.waiting import wait_until

DEV = "h1"
KEYS = DeviceKeys(DEV)
CODEC = MsgpackCodec()


@pytest.fixture(scope="module")
def session():
    sess = open_session(listener(free_port()))
    yield sess
    sess.close()


@pytest.fixture
def node(session):
    n = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV))
    yield n
    n.close()


def heartbeat(boot: str, seq: int = 1, faults: int = 0) -> bytes:
    return CODEC.dumps(
        s.HeartbeatWire(
            v=1, device=DEV, node="planner", boot=boot, seq=seq, wall=0.0, t=0.0,
            mode="planning", faults=faults,
        )
    )  # fmt: skip


def command(kind: str, cid: int, **kw) -> bytes:
    return CODEC.dumps(s.CommandWire(v=1, device=DEV, id=cid, kind=kind, sender="t", **kw))


def plan_near(st, seq: int, boot: str, offset: float = 0.0, dt: float = 0.02) -> bytes:
    eta = np.tile(st.eta, (20, 1))
    eta[:, 0] += offset
    eta[:, 3] += offset
    seg = PlanSegment(t0=st.t, dt=dt, eta=eta, mu=np.tile(st.mu, (20, 1)), source="ddpc",
                      seq=seq, stamp=st.t)  # fmt: skip
    return CODEC.encode_plan(seg, DEV, boot, 0.1)


def steps(node, n: int) -> None:
    for _ in range(n):
        node.step()


class Acks:
    """Every acknowledgement on the device's ack key, by id."""

    def __init__(self, session):
        self.by_id: dict[int, s.AckWire] = {}
        self._sub = session.declare_subscriber(KEYS.ack, self._on)

    def _on(self, sample):
        ack = CODEC.decode_ack(sample.payload.to_bytes())
        self.by_id[ack.id] = ack

    def close(self):
        self._sub.undeclare()


@pytest.fixture
def acks(session):
    a = Acks(session)
    yield a
    a.close()


# -- plans: source and boot of the live planner, plausibility ---------------------------------
def test_forged_plans_from_another_boot_or_far_away_are_rejected(session, node):
    """Why: "forged plans from any boot id (a plan with the CoM 2 m away was accepted and the
    device fell)"; CLI list: "a plan with dt = 1e9 accepted"."""
    session.put(KEYS.heartbeat("planner"), heartbeat("live"))
    # the node follows the live boot once its heartbeat arrived (a fresh-clone CI run sent
    # the plans before: all three rejected for their boot, (3, 0) counted)
    assert wait_until(lambda: node.planner.boot == "live")
    steps(node, 5)
    st = node.state
    session.put(KEYS.plan, plan_near(st, 1, "forger"))  # plausible, but not the live planner's
    session.put(KEYS.plan, plan_near(st, 2, "live", offset=2.0))  # the CoM 2 m away
    session.put(KEYS.plan, plan_near(st, 3, "live", dt=1e9))
    assert wait_until(lambda: node.counters.get("plan_rx") == 3)
    steps(node, 1)
    c = node.counters
    assert (c.get("plan_rejected_boot"), c.get("plan_rejected_implausible")) == (1, 1)
    assert c.get("plan_rejected_dt") == 1 and c.get("plan_accepted") == 0
    session.put(KEYS.plan, plan_near(node.state, 4, "live"))  # the live planner's own
    assert wait_until(lambda: node.counters.get("plan_rx") == 4)
    steps(node, 1)
    assert c.get("plan_accepted") == 1


def test_forged_heartbeat_from_another_boot_does_not_latch_planner_lost(session):
    """Why: "a forged planner heartbeat from another boot latches PLANNER_LOST"."""
    cfg = ExoNodeConfig(DEV, planner_timeout=1.0)
    node = ExoNode(session, FakeExoskeleton(), cfg)
    try:
        session.put(KEYS.heartbeat("planner"), heartbeat("live"))
        assert wait_until(lambda: node.planner.boot == "live")  # heard before the forger
        steps(node, 3)
        session.put(KEYS.heartbeat("planner"), heartbeat("forger", faults=Fault.QP_FAILURE))
        assert wait_until(lambda: node.counters.get("planner_hb_rx") == 2)
        steps(node, 3)
        assert node.faults == 0, hex(node.faults)
        assert node.counters.get("planner_hb_other_boot") == 1
        assert node.planner.boot == "live"
    finally:
        node.close()


def test_a_forged_heartbeat_taking_over_before_the_loop_saw_the_loss_latches_no_qp_failure(
    session,
):
    """Found by the soak on a loaded machine: the live planner went silent past the timeout,
    and a forged heartbeat claiming QP_FAILURE arrived before the (starved) control loop had
    latched PLANNER_LOST; it took over and its claim was believed (0x44 latched while the
    device was supposed to stand only for the loss). A takeover now latches PLANNER_LOST itself,
    so the claim of the process heard after the loss waits for the operator's reset."""
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, planner_timeout=0.2))
    try:
        session.put(KEYS.heartbeat("planner"), heartbeat("live"))
        assert wait_until(lambda: node.counters.get("planner_hb_rx") == 1)
        steps(node, 3)
        time.sleep(0.3)  # the planner is silent past the timeout; no tick runs meanwhile
        session.put(KEYS.heartbeat("planner"), heartbeat("forger", faults=Fault.QP_FAILURE))
        assert wait_until(lambda: node.counters.get("planner_hb_rx") == 2)
        assert node.planner.boot == "forger"  # a process heard after a loss takes over
        steps(node, 3)
        assert node.faults & Fault.PLANNER_LOST
        assert not node.faults & Fault.QP_FAILURE, hex(node.faults)
    finally:
        node.close()


# -- bounded memory ---------------------------------------------------------------------------
def _peak_during(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_two_forged_plans_far_apart_cost_no_memory(session, node):
    """Why: "Two plans from one boot with seq 1 and 3e9+1 ... grows ddpc sim by ~0.4 GB/s"."""
    node._on_planner_hb(heartbeat("b"))  # from the live (unsigned) planner's boot id
    st = node.step()

    def probe():
        session.put(KEYS.plan, plan_near(st, 1, "b"))
        session.put(KEYS.plan, plan_near(st, 2_000_001, "b"))
        assert wait_until(lambda: node.counters.get("plan_rx") == 2)

    peak = _peak_during(probe)  # today's set of holes: ~100 MB for this jump
    assert peak < 2_000_000, f"{peak / 1e6:.1f} MB allocated for a gap of 2e6"
    session.put(KEYS.plan, plan_near(st, 3_000_000_001, "b"))  # the jump: instant
    assert wait_until(lambda: node.counters.get("plan_rx") == 3)
    rep = node.plan_seq.get("b").report()
    assert rep.missing == 3_000_000_001 - 3 and len(rep.missing_seqs) == 256


def test_forged_boot_ids_do_not_grow_the_sequence_table(session, node):
    """Why: "The per-boot sequence dict also grows with every forged boot id"."""
    node._on_planner_hb(heartbeat("live"))
    st = node.step()
    for i in range(100):
        session.put(KEYS.plan, plan_near(st, 1, f"forged{i}"))
    assert wait_until(lambda: node.counters.get("plan_rx") == 100)
    # following a planner: another boot's plans are refused before any accounting
    assert len(node.plan_seq) == 0 and node.counters.get("plan_rejected_boot") == 100
    alone = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, require_planner=False))
    try:  # a standalone device accounts for any boot's plans: in a bounded table
        st = alone.step()
        rx = alone.counters.get("plan_rx")
        for i in range(100):
            session.put(KEYS.plan, plan_near(st, 1, f"forged{i}"))
        assert wait_until(lambda: alone.counters.get("plan_rx") == rx + 100)
        assert len(alone.plan_seq) <= 8 and alone.plan_seq.evicted == 100 - len(alone.plan_seq)
    finally:
        alone.close()


def _state(seq: int) -> bytes:
    from core.types import ExoState

    return CODEC.encode_state(ExoState(t=seq * 1e-3, seq=seq), DEV)


def test_two_forged_states_far_apart_cost_the_planner_no_memory(session):
    """Why: "the same with forged states against the planner (3.3 GB in 12 s)"."""
    p = PlannerNode(session, FakePlanner(), PlannerNodeConfig(DEV))
    try:

        def probe():
            session.put(KEYS.state, _state(1))
            session.put(KEYS.state, _state(2_000_001))
            assert wait_until(lambda: p.counters.get("state_rx") == 2)

        peak = _peak_during(probe)
        assert peak < 2_000_000, f"{peak / 1e6:.1f} MB allocated for a gap of 2e6"
        session.put(KEYS.state, _state(3_000_000_001))
        assert wait_until(lambda: p.counters.get("state_rx") == 3)
        assert p.state_seq.report().missing == 3_000_000_001 - 3
    finally:
        p.stop()


def test_oversized_messages_are_dropped_unread(session, node):
    session.put(KEYS.cmd, b"\x00" * 10_000_000)
    session.put(KEYS.plan, b"\x00" * 10_000_000)
    assert wait_until(lambda: node.counters.get("plan_drop_oversize") == 1)
    assert node.counters.get("cmd_drop_oversize") == 1


def test_a_huge_message_is_discarded_by_the_transport_before_the_node():
    """A peer's 16 MB message (sent blocking, so that its own queue cannot drop it) is
    discarded by the receiving transport: the bridge sets ``max_message_size`` (Zenoh's 1 GiB
    default reassembles it in memory first; on that default this test fails). A 64 KB one
    still reaches the node's subscriber and is dropped there unread; the link goes on."""
    import zenoh

    port = free_port()
    dev = open_session(listener(port))
    n = ExoNode(dev, FakeExoskeleton(), ExoNodeConfig(DEV))
    peer = open_session(connector(port), wait=10.0)
    try:
        assert wait_until(lambda: peer.put(KEYS.cmd, b"") or n.counters.get("cmd_drop_malformed"))
        pub = peer.declare_publisher(KEYS.cmd, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(b"\x00" * (MAX_MESSAGE_BYTES * 16))
        pub.put(b"\x00" * 65_536)
        pub.put(command("ping", 1))
        assert wait_until(lambda: n.counters.get("cmd_rx") == 1, 10.0)  # the link lives
        assert n.counters.get("cmd_drop_oversize") == 1  # the 64 KB one only
        pub.undeclare()
    finally:
        peer.close()
        n.close()
        dev.close()


# -- commands: the E-STOP lane, a bounded queue --------------------------------------------
def test_estop_is_never_dropped_behind_a_command_flood(session, node, acks):
    """Why: "E-STOP can be starved: commands share one 256-entry queue; during a command
    flood 2 of 5 e-stops were never acknowledged"."""
    node.step()
    session.put(KEYS.cmd, command("estop", 1))  # on the command key, as an old client sends
    for i in range(300):  # a flood before the loop's next tick
        session.put(KEYS.cmd, command("ping", 100 + i))
    c = node.counters
    assert wait_until(lambda: c.get("cmd_rx") + c.get("cmd_drop_rate") == 301)  # the stream's burst
    assert node.faults & Fault.ESTOP  # latched on arrival, before any tick
    assert wait_until(lambda: 1 in acks.by_id) and acks.by_id[1].ok  # acknowledged as latched
    steps(node, 1)
    assert node.backend.faults & Fault.ESTOP  # the device latched it at the next tick

    def refused():  # over the sender's rate or the queue's size
        return [a.message for a in list(acks.by_id.values()) if not a.ok]

    # one sender: its refusals are acknowledged 5 times a second (REFUSALS_PER_SENDER), the
    # rest counted; every one has its reason
    assert wait_until(lambda: len(refused()) >= 5)
    reasons = ("commands/s", "queue full", "already wait")
    assert all(any(r in m for r in reasons) for m in refused()), refused()
    def n_refused():
        return sum(v for k, v in c.snapshot().items() if k.startswith("cmd_refused_")
                   and k != "cmd_refused_unacked")  # fmt: skip

    assert n_refused() >= 200
    assert wait_until(lambda: c.get("cmd_refused_unacked") == n_refused() - len(refused()))


def test_full_queue_refuses_with_the_reason(session, acks):
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, queue_max=4))
    try:
        for i in range(6):  # six senders: one each (a sender may fill a quarter of the queue)
            wire = s.CommandWire(v=1, device=DEV, id=10 + i, kind="ping", sender=f"t{i}")
            session.put(KEYS.cmd, CODEC.dumps(wire))
        assert wait_until(lambda: node.counters.get("cmd_rx") == 6)
        assert wait_until(lambda: {14, 15} <= set(acks.by_id))
        assert all(not acks.by_id[i].ok and "queue full" in acks.by_id[i].message
                   for i in (14, 15))  # fmt: skip
        steps(node, 1)
        assert wait_until(
            lambda: all(acks.by_id.get(i) and acks.by_id[i].ok for i in range(10, 14))
        )
        assert node.counters.get("cmd_refused_queue_full") == 2
    finally:
        node.close()


def test_a_flooding_sender_leaves_room_and_an_answer_for_the_operator(session, acks):
    """Why (issue 12, soak): under a command flood from a holder of the operator's certificate
    the console's start got "no acknowledgement within 2 s": the flood's valid commands filled
    the queue (cmd_refused_queue_full) and its refusals used up every refusal acknowledgement
    (cmd_refused_unacked), so the operator was refused and never told."""
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, queue_max=16))
    try:
        for i in range(150):  # the loop is starved: nothing runs meanwhile
            wire = s.CommandWire(v=1, device=DEV, id=1000 + i, kind="ping", sender="flood")
            session.put(KEYS.cmd, CODEC.dumps(wire))
        assert wait_until(lambda: node.counters.get("cmd_rx") == 150)
        assert node.intake.waiting <= 4  # a quarter of the queue at most
        op = s.CommandWire(v=1, device=DEV, id=7, kind="ping", sender="operator")
        session.put(KEYS.cmd, CODEC.dumps(op))
        assert wait_until(lambda: node.counters.get("cmd_rx") == 151)
        steps(node, 2)
        assert wait_until(lambda: 7 in acks.by_id) and acks.by_id[7].ok  # queued and run
        for i in range(60):  # the operator over its own rate: refused, and told so
            wire = s.CommandWire(v=1, device=DEV, id=2000 + i, kind="ping", sender="operator")
            session.put(KEYS.cmd, CODEC.dumps(wire))
        assert wait_until(lambda: node.counters.get("cmd_rx") == 211)
        assert wait_until(lambda: any(not a.ok for i, a in acks.by_id.items() if i >= 2000))
    finally:
        node.close()


def test_estop_from_the_client_crosses_a_flood_from_another_thread(session, node):
    client = BridgeClient(session, DEV)
    stop = threading.Event()

    def flood():
        junk = command("set_step_length", 1, value=0.1)
        while not stop.is_set():
            session.put(KEYS.cmd, junk)
            session.put(KEYS.plan, b"\x93\x01\x02")

    ticker = threading.Thread(target=lambda: [node.step() for _ in iter(stop.is_set, True)])
    flooders = [threading.Thread(target=flood) for _ in range(2)]
    try:
        ticker.start()
        for th in flooders:
            th.start()
        time.sleep(0.2)
        results = [client.estop(timeout=5.0) for _ in range(5)]
        assert all(r.acked and r.ok for r in results), results
        assert node.faults & Fault.ESTOP
    finally:
        stop.set()
        for th in (ticker, *flooders):
            th.join(5)
        client.close()


# -- profiles by name ------------------------------------------------------------------------
def test_profile_paths_from_the_wire_are_refused_and_the_loop_lives(session, acks):
    """Why: "A profile command naming /bin/ls raises UnicodeDecodeError inside the control
    loop and ddpc sim exits ... Any path is read; the ack leaks whether a file exists"."""
    from bridge.sim_adapter import make_sim_backend

    node = ExoNode(session, make_sim_backend(), ExoNodeConfig(DEV, require_planner=False))
    stop = threading.Event()
    loop = threading.Thread(target=node.run, args=(stop,), daemon=True)
    loop.start()
    try:
        session.put(KEYS.cmd, command("profile", 1, profile="/bin/ls"))
        assert wait_until(lambda: 1 in acks.by_id, 20.0), "no answer: the loop died"
        assert not acks.by_id[1].ok and loop.is_alive()
        for cid, path in ((2, "/etc/passwd"), (3, "/no/such.toml"), (4, "/dev/zero")):
            session.put(KEYS.cmd, command("profile", cid, profile=path))
        assert wait_until(lambda: {2, 3, 4} <= set(acks.by_id), 20.0)
        messages = {acks.by_id[i].message for i in (1, 2, 3, 4)}
        assert len(messages) == 1, messages  # the same words whether a file exists or not
        assert "unknown profile" in messages.pop()
        session.put(KEYS.cmd, command("profile", 5, profile="user163_52kg", value=10.0))
        assert wait_until(lambda: 5 in acks.by_id, 60.0)
        assert acks.by_id[5].ok, acks.by_id[5].message
        assert node.backend.exo.model.profile.name == "user163_52kg+10kg"
        t = node.t_now
        assert wait_until(lambda: node.t_now > t + 0.01) and loop.is_alive()
    finally:
        stop.set()
        loop.join(5)
        node.close()


# -- pushes -------------------------------------------------------------------------------------
def test_pushes_are_bounded_and_only_while_walking_or_standing(session, node, acks):
    """Why: "Push is unbounded: 1e6 N for 100 s is accepted (even idle)"."""
    node.step()
    session.put(KEYS.cmd, command("push", 1, value=50.0, duration=0.5))  # idle
    assert wait_until(lambda: node.counters.get("cmd_rx") == 1)
    steps(node, 1)
    node.backend.command("start")
    steps(node, 2)
    for cid, (force, dur) in enumerate(((1e6, 100.0), (50.0, 100.0), (0.0, 0.5)), start=2):
        session.put(KEYS.cmd, command("push", cid, value=force, duration=dur))
    session.put(KEYS.cmd, command("push", 5, value=200.0, duration=0.5))
    session.put(KEYS.cmd, command("push", 6, value=200.0, duration=0.5))  # 400 N in all
    assert wait_until(lambda: node.counters.get("cmd_rx") == 6)
    steps(node, 1)
    assert wait_until(lambda: set(range(1, 7)) <= set(acks.by_id))
    a = acks.by_id
    assert not a[1].ok and "idle" in a[1].message
    assert not a[2].ok and "force" in a[2].message
    assert not a[3].ok and "duration" in a[3].message
    assert not a[4].ok and "force" in a[4].message
    assert a[5].ok and not a[6].ok and "still act" in a[6].message
    pushes = [kw for kind, kw in node.backend.commands if kind == "push"]
    assert pushes == [{"force": 200.0, "duration": 0.5, "direction": (-1.0, 0.0, 0.0)}]
    steps(node, 501)  # the first push has ended: a new one is accepted
    session.put(KEYS.cmd, command("push", 7, value=200.0, duration=0.5))
    assert wait_until(lambda: node.counters.get("cmd_rx") == 7)
    steps(node, 1)
    assert wait_until(lambda: 7 in acks.by_id) and acks.by_id[7].ok


# -- the planner node's settings ----------------------------------------------------------------
class BrittlePlanner(FakePlanner):
    """A planner whose settings parser fails the way a profile path from the wire made the
    console's fail (reading a binary file as TOML)."""

    def configure(self, kind: str, **args):
        if kind == "apply":
            b"\xff".decode()  # UnicodeDecodeError, not a DdpcError
        return super().configure(kind, **args)


def test_a_failing_planner_setting_is_refused_and_planning_goes_on(session):
    p = PlannerNode(session, BrittlePlanner(), PlannerNodeConfig(DEV))
    p.start()
    client = BridgeClient(session, DEV)
    try:
        res = client.configure_planner("apply", profile="/bin/ls", timeout=5.0)
        assert res.acked and not res.ok and "UnicodeDecodeError" in res.message
        assert client.configure_planner("set_horizon", n=7, timeout=5.0).ok  # still serving
        before = p.counters.get("plan_solved")
        for k in range(1, 30):  # states of new 10 ms slots: the worker still lives and plans
            session.put(KEYS.state, _state(k * 10))
            time.sleep(0.01)
        solved = p.counters.get
        assert wait_until(lambda: solved("plan_solved") > before), str(p.counters.snapshot())
    finally:
        client.close()
        p.stop()
