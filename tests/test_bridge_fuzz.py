"""Property-based fuzzing (Hypothesis) of every decoder and command handler of the bridge.

Random and mutated messages must never raise out of a decoder except as ``BridgeError``, never
raise out of a node's callbacks or control loop, never latch a fault the input did not earn,
get every command acknowledged, and leave every queue and table of the nodes bounded. The
sequence accounting is checked against an independent naive reference (an unbounded set of
holes). Runs are derandomized: the same examples every time.
"""

import itertools
import math

import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bridge import schema as s
from bridge.client import BridgeClient
from bridge.codec import JsonCodec, MsgpackCodec
from bridge.exo_node import MAX_BOOTS, ExoNode, ExoNodeConfig
from bridge.keys import DeviceKeys
from bridge.planner_node import CONFIGS_MAX, PlannerNode, PlannerNodeConfig
from bridge.seqwatch import KEEP, RESTART_BELOW, SeqWatch
from bridge.session import free_port, listener, open_session
from bridge.testing import FakeExoskeleton, FakePlanner
from core.errors import BridgeError
from core.types import ExoState, Fault, PlanSegment
from tests.waiting import wait_until

DEV = "fz"
KEYS = DeviceKeys(DEV)
CODEC = MsgpackCodec()
FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
IDS = itertools.count(1)


@pytest.fixture(scope="module")
def session():
    sess = open_session(listener(free_port()))
    yield sess
    sess.close()


# -- valid messages of every type, to mutate ---------------------------------------------------
def _valid_messages() -> dict[str, bytes]:
    z = np.zeros
    st_ = ExoState(t=1.0, seq=5, eta=np.array([0.0, 0.08, 0.83, 0.0, -0.08, 0.83]))
    seg = PlanSegment(t0=1.0, dt=0.02, eta=z((20, 6)), mu=z((20, 4)), seq=3, stamp=1.0)
    hb = s.HeartbeatWire(v=1, device=DEV, node="planner", boot="b", seq=1, wall=0.0, t=1.0,
                         mode="planning", faults=0)  # fmt: skip
    status = s.StatusWire(v=1, device=DEV, node="device", boot="b", seq=1, wall=0.0, t=1.0,
                          mode="idle", faults=0, counters={"a": 1}, info={"r": "p"})  # fmt: skip
    return {
        "state": CODEC.encode_state(st_, DEV),
        "plan": CODEC.encode_plan(seg, DEV, "b", 0.1),
        "command": CODEC.dumps(s.CommandWire(v=1, device=DEV, id=1, kind="push", value=10.0)),
        "planner_command": CODEC.dumps(
            s.PlannerCommandWire(v=1, device=DEV, id=1, kind="apply", args={"x": [1.0, "a"]})
        ),
        "ack": CODEC.dumps(s.AckWire(v=1, device=DEV, id=1, ok=True, message="m", node="d")),
        "heartbeat": CODEC.dumps(hb),
        "status": CODEC.dumps(status),
    }


VALID = _valid_messages()
DECODERS = {
    "state": "decode_state",
    "plan": "decode_plan",
    "command": "decode_command",
    "planner_command": "decode_planner_command",
    "ack": "decode_ack",
    "heartbeat": "decode_heartbeat",
    "status": "decode_status",
}

WILD = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**64 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=40),
    st.binary(max_size=200),
    st.lists(st.floats(allow_nan=True), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(-(2**63), 2**63), max_size=3),
)
"""Any msgpack value a forger could put in a field."""


@st.composite
def mutated(draw, name: str) -> bytes:
    """A valid message of type ``name`` with fields replaced, dropped or added, or its bytes
    flipped, cut or extended."""
    raw = VALID[name]
    if draw(st.booleans()):
        d = msgspec.msgpack.decode(raw)
        keys = sorted(d)
        for _ in range(draw(st.integers(1, 4))):
            action = draw(st.sampled_from(("set", "drop", "add")))
            key = draw(st.sampled_from(keys))
            if action == "set":
                d[key] = draw(WILD)
            elif action == "drop":
                d.pop(key, None)
            else:
                d[draw(st.text(max_size=8))] = draw(WILD)
        return msgspec.msgpack.encode(d)
    b = bytearray(raw)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(("flip", "cut", "insert")))
        if op == "flip" and b:
            i = draw(st.integers(0, len(b) - 1))
            b[i] = draw(st.integers(0, 255))
        elif op == "cut":
            b = b[: draw(st.integers(0, len(b)))]
        else:
            i = draw(st.integers(0, len(b)))
            b[i:i] = draw(st.binary(min_size=1, max_size=16))
    return bytes(b)


ANY_BYTES = st.one_of(st.binary(max_size=300), *(mutated(n) for n in VALID))


@pytest.mark.parametrize("codec", [MsgpackCodec(), JsonCodec()], ids=["msgpack", "json"])
@pytest.mark.parametrize("name", sorted(DECODERS))
@FUZZ
@given(data=st.data())
def test_decoders_only_ever_raise_bridge_error(codec, name, data):
    raw = data.draw(st.one_of(mutated(name), st.binary(max_size=300)))
    decode = getattr(codec, DECODERS[name])
    try:
        msg = decode(raw, DEV)
    except BridgeError as exc:
        assert exc.diagnostics.get("reason") in ("malformed", "version", "invalid", "nonfinite",
                                                 "foreign")  # fmt: skip
        return
    # what decodes is whole and valid
    if name == "state":
        assert msg.seq >= 0 and msg.mode in s.MODES and np.isfinite(msg.q).all()
    elif name == "plan":
        seg = msg.segment
        assert seg.eta.shape == (seg.n, 6) and np.isfinite(seg.eta).all() and seg.dt > 0
    elif name == "command":
        assert msg.kind in s.COMMAND_KINDS and math.isfinite(msg.value) and msg.id >= 0


# -- the device node's handlers ------------------------------------------------------------------
COMMANDS = st.fixed_dictionaries(
    {
        "v": st.just(1),
        "device": st.just(DEV),
        "kind": st.sampled_from(sorted(s.COMMAND_KINDS)),
        "sender": st.sampled_from(("console", "x", "")),
        "value": st.one_of(st.floats(-1e7, 1e7), st.sampled_from((math.nan, math.inf))),
        "duration": st.floats(-10.0, 200.0),
        "direction": st.tuples(*(st.floats(-2.0, 2.0),) * 3),
        "profile": st.sampled_from(("default", "other", "/bin/ls", "/dev/zero", "../x", "é", "")),
    }
)


class Acks:
    def __init__(self, session):
        self.ids: set[int] = set()
        self._sub = session.declare_subscriber(KEYS.ack, self._on)

    def _on(self, sample):
        self.ids.add(CODEC.decode_ack(sample.payload.to_bytes()).id)

    def close(self):
        self._sub.undeclare()


@FUZZ
@given(cmds=st.lists(COMMANDS, min_size=1, max_size=12), lane=st.lists(st.booleans()))
def test_random_commands_never_raise_latch_only_what_they_ask_and_are_all_acked(
    session, cmds, lane
):
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, planner_timeout=10.0))
    acks = Acks(session)
    try:
        node.step()
        sent, allowed = set(), 0
        for i, c in enumerate(cmds):
            c = {**c, "id": next(IDS)}
            finite = all(math.isfinite(x) for x in (c["value"], c["duration"], *c["direction"]))
            if not finite:
                allowed |= Fault.NONFINITE
            elif c["duration"] >= 0:
                sent.add(c["id"])  # a valid command: it must be answered
                if c["kind"] == "estop":
                    allowed |= Fault.ESTOP
            on_lane = i < len(lane) and lane[i] and c["kind"] in ("estop", "stop")
            (node._on_lane if on_lane else node._on_cmd)(msgspec.msgpack.encode(c))
            node.step()
        for _ in range(3):
            node.step()
        assert node.faults & ~allowed == 0, (hex(node.faults), hex(allowed))
        assert wait_until(lambda: sent <= acks.ids), sent - acks.ids
        assert node.intake.waiting == 0 and len(node.wire_pushes) <= node.config.push.max_active
    finally:
        acks.close()
        node.close()


PLAN_FIELDS = st.fixed_dictionaries(
    {
        "boot": st.sampled_from(("live", "other", "x" * 64)) | st.text(max_size=12),
        "seq": st.integers(0, 2**63),
        "t0": st.floats(-1e3, 1e3),
        "dt": st.floats(1e-6, 1e9),
        "n": st.integers(1, 60),
        "offset": st.floats(-5.0, 5.0),
        "source": st.sampled_from(sorted(s.plan_sources())),
    }
)


@FUZZ
@given(plans=st.lists(PLAN_FIELDS, min_size=1, max_size=30), junk=st.lists(ANY_BYTES, max_size=8))
def test_random_plans_and_garbage_never_raise_or_latch_and_stay_bounded(session, plans, junk):
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, planner_timeout=10.0))
    try:
        live = s.HeartbeatWire(v=1, device=DEV, node="planner", boot="live", seq=1, wall=0.0,
                               t=0.0, mode="planning", faults=0)  # fmt: skip
        node._on_planner_hb(CODEC.dumps(live))
        st_ = node.step()
        for p in plans:
            n = p["n"]
            eta = np.tile(st_.eta, (n, 1)) + p["offset"]
            seg = PlanSegment(t0=st_.t + p["t0"] * 1e-3, dt=p["dt"], eta=eta, mu=np.zeros((n, 4)),
                              source=p["source"], seq=p["seq"], stamp=st_.t)  # fmt: skip
            node._on_plan(CODEC.encode_plan(seg, DEV, p["boot"], 0.0))
        for raw in junk:
            for cb in (node._on_plan, node._on_cmd, node._on_lane, node._on_planner_hb,
                       node._on_planner_status):  # fmt: skip
                cb(raw)
        for _ in range(3):
            st_ = node.step()
        assert node.faults & ~(Fault.NONFINITE | Fault.STALE_PLAN) == 0, hex(node.faults)
        assert len(node.plan_seq) <= MAX_BOOTS and len(node._plans) == 0
        assert node.counters.get("callback_errors") == 0
        accepted = node.counters.get("plan_accepted")
        assert accepted <= sum(p["boot"] == "live" for p in plans)
    finally:
        node.close()


@FUZZ
@given(beats=st.lists(st.tuples(st.sampled_from(("live", "a", "b", "")), st.integers(0, 127)),
                      max_size=20))  # fmt: skip
def test_forged_heartbeats_never_latch_planner_lost_while_the_live_one_beats(session, beats):
    node = ExoNode(session, FakeExoskeleton(), ExoNodeConfig(DEV, planner_timeout=10.0))
    try:
        live_faults = 0
        for boot, faults in [("live", 0), *beats]:
            hb = s.HeartbeatWire(v=1, device=DEV, node="planner", boot=boot, seq=1, wall=0.0,
                                 t=0.0, mode="planning", faults=faults)  # fmt: skip
            node._on_planner_hb(CODEC.dumps(hb))
            if boot == "live":
                live_faults |= faults
            node.step()
        assert node.faults & Fault.PLANNER_LOST == 0 and node.planner.boot == "live"
        assert bool(node.faults & Fault.QP_FAILURE) == bool(live_faults & Fault.QP_FAILURE)
    finally:
        node.close()


# -- the planner node and the client ---------------------------------------------------------
@pytest.fixture(scope="module")
def planner_node(session):
    p = PlannerNode(session, FakePlanner(), PlannerNodeConfig(DEV))  # not started: stepped here
    yield p
    p.stop()


@FUZZ
@given(junk=st.lists(ANY_BYTES, max_size=10), seqs=st.lists(st.integers(0, 2**62), max_size=10))
def test_planner_node_takes_garbage_and_forged_states_without_raising(planner_node, junk, seqs):
    p = planner_node
    before = p.state_seq.report().received
    for q in seqs:
        p._on_state(CODEC.encode_state(ExoState(t=q * 1e-3 % 1e6, seq=q), DEV))
    for raw in junk:
        p._on_state(raw)
        p._on_config(raw)
    assert p.counters.get("callback_errors") == 0 and len(p._configs) <= CONFIGS_MAX
    rep = p.state_seq.report()
    assert len(rep.missing_seqs) <= KEEP and rep.received >= before + len(seqs)
    assert len(p._states) <= p._states.maxlen


@FUZZ
@given(junk=st.lists(ANY_BYTES, max_size=10), nodes=st.lists(st.text(max_size=8), max_size=30))
def test_client_takes_garbage_and_forged_node_names_with_bounded_tables(session, junk, nodes):
    c = BridgeClient(session, DEV)
    try:
        for raw in junk:
            for cb in (c._on_state, c._on_plan, c._on_ack, c._on_status, c._on_heartbeat):
                cb(raw)
        for name in nodes:
            hb = s.HeartbeatWire(v=1, device=DEV, node=name, boot="b", seq=1, wall=0.0, t=0.0,
                                 mode="idle", faults=0)  # fmt: skip
            c._on_heartbeat(CODEC.dumps(hb))
        assert len(c._peers) <= 3 and len(c._status) <= 3 and not c._acks
    finally:
        c.close()


# -- sequence accounting against a naive reference --------------------------------------------
class NaiveSeqWatch:
    """The unbounded reference: every hole in a set (what main's SeqWatch did)."""

    def __init__(self):
        self.last, self.holes, self.late, self.dup = -1, set(), 0, 0

    def see(self, q):
        if self.last < 0:
            self.last = q
        elif q > self.last:
            self.holes.update(range(self.last + 1, q))
            self.last = q
        elif q in self.holes:
            self.holes.discard(q)
            self.late += 1
        else:
            self.dup += 1


@settings(max_examples=200, deadline=None, derandomize=True)
@given(seqs=st.lists(st.integers(0, 3000), min_size=1, max_size=200))
def test_seqwatch_agrees_with_the_naive_reference_within_its_window(seqs):
    ref, w, top = NaiveSeqWatch(), SeqWatch(), -1
    for q in seqs:
        if q < top - RESTART_BELOW:
            continue  # no restarts (tested apart)
        top = max(top, q)
        ref.see(q)
        w.see(q)
    r = w.report()
    assert (r.missing, r.late, r.duplicates, r.untracked) == (len(ref.holes), ref.late, ref.dup, 0)
    assert set(r.missing_seqs) <= ref.holes
    if len(ref.holes) <= KEEP:
        assert r.missing_seqs == tuple(sorted(ref.holes))


@settings(max_examples=100, deadline=None, derandomize=True)
@given(seqs=st.lists(st.integers(0, 2**63), min_size=2, max_size=50))
def test_seqwatch_memory_is_constant_whatever_the_numbers(seqs):
    w = SeqWatch()
    for q in seqs:
        w.see(q)
    assert len(w._first_holes) <= KEEP and w._mask.bit_length() <= 4097
