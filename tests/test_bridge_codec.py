"""Wire schema: exact round trips and counted rejection of every kind of bad message."""

import msgspec
import numpy as np
import pytest

from bridge import schema as s
from bridge.codec import JsonCodec, MsgpackCodec, make_codec
from core.errors import BridgeError
from core.types import ExoState, PlanSegment


def _state(seed=0):
    rng = np.random.default_rng(seed)
    return ExoState(
        t=1.234,
        seq=1234,
        stance=1,
        phase=0.37,
        step_index=3,
        eta=rng.normal(size=6),
        mu=rng.normal(size=4),
        com=rng.normal(size=3),
        cop=rng.normal(size=2),
        foot_l=rng.normal(size=3),
        foot_r=rng.normal(size=3),
        force_l=612.5,
        force_r=3.25,
        base=rng.normal(size=7),
        q=rng.normal(size=12),
        qd=rng.normal(size=12),
        tau=rng.normal(size=12),
        faults=5,
        mode="walking",
    )


def _plan(n=20, seed=1):
    rng = np.random.default_rng(seed)
    return PlanSegment(
        t0=1.23,
        dt=0.02,
        eta=rng.normal(size=(n, 6)),
        mu=rng.normal(size=(n, 4)),
        source="lip",
        status="solved",
        seq=7,
        stamp=1.23,
        stance=1,
    )


@pytest.mark.parametrize("codec", [MsgpackCodec(), JsonCodec()], ids=["msgpack", "json"])
def test_state_round_trip_is_exact(codec):
    st = _state()
    out = codec.decode_state(codec.encode_state(st, "dev1"), "dev1")
    for name in (
        "t",
        "seq",
        "stance",
        "phase",
        "step_index",
        "force_l",
        "force_r",
        "faults",
        "mode",
    ):
        assert getattr(out, name) == getattr(st, name)
    for name in s.StateWire.ARRAYS:
        np.testing.assert_array_equal(getattr(out, name), getattr(st, name))


@pytest.mark.parametrize("codec", [MsgpackCodec(), JsonCodec()], ids=["msgpack", "json"])
def test_plan_round_trip_is_exact(codec):
    p = _plan()
    out = codec.decode_plan(codec.encode_plan(p, "dev1", "boot1", 1.5), "dev1")
    assert out.boot == "boot1" and out.solve_ms == 1.5
    seg = out.segment
    assert (seg.t0, seg.dt, seg.seq, seg.stamp, seg.stance, seg.source, seg.status) == (
        1.23,
        0.02,
        7,
        1.23,
        1,
        "lip",
        "solved",
    )
    np.testing.assert_array_equal(seg.eta, p.eta)
    np.testing.assert_array_equal(seg.mu, p.mu)


def _reason(fn):
    with pytest.raises(BridgeError) as info:
        fn()
    return info.value.diagnostics["reason"]


def test_truncated_and_garbage_messages_are_malformed():
    c = MsgpackCodec()
    data = c.encode_state(_state(), "d")
    for cut in (1, 10, len(data) // 2, len(data) - 1):
        assert _reason(lambda cut=cut: c.decode_state(data[:cut], "d")) == "malformed"
    rng = np.random.default_rng(3)
    for _ in range(50):
        junk = rng.integers(0, 256, size=int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        assert _reason(lambda junk=junk: c.decode_plan(junk, "d")) in ("malformed", "version")
    assert _reason(lambda: c.decode_plan(data, "d")) == "malformed"  # a state is not a plan


def test_wrong_version_is_reported_as_version():
    c = MsgpackCodec()
    wire = msgspec.msgpack.decode(c.encode_plan(_plan(), "d", "b", 0.0))
    wire["v"] = 2
    assert _reason(lambda: c.decode_plan(msgspec.msgpack.encode(wire), "d")) == "version"
    wire["extra"] = 1  # a v2 message with new fields is still a version error, not garbage
    assert _reason(lambda: c.decode_plan(msgspec.msgpack.encode(wire), "d")) == "version"


def test_nonfinite_bad_shape_bad_enum_and_foreign_device():
    c = MsgpackCodec()
    wire = msgspec.msgpack.decode(c.encode_plan(_plan(n=4), "d", "b", 0.0))

    def with_(**kw):
        return msgspec.msgpack.encode({**wire, **kw})

    eta = np.zeros((4, 6))
    eta[2, 3] = np.nan
    assert _reason(lambda: c.decode_plan(with_(eta=eta.tobytes()), "d")) == "nonfinite"
    assert _reason(lambda: c.decode_plan(with_(dt=float("inf")), "d")) == "nonfinite"
    assert _reason(lambda: c.decode_plan(with_(n=5), "d")) == "invalid"
    assert _reason(lambda: c.decode_plan(with_(n=0, eta=b"", mu=b""), "d")) == "invalid"
    assert _reason(lambda: c.decode_plan(with_(dt=-0.02), "d")) == "invalid"
    assert _reason(lambda: c.decode_plan(with_(source="magic"), "d")) == "invalid"
    assert _reason(lambda: c.decode_plan(with_(stance=2), "d")) == "invalid"
    assert _reason(lambda: c.decode_plan(with_(), "other")) == "foreign"
    assert c.decode_plan(with_(), None).segment.n == 4  # no device check requested


def test_command_validation():
    c = MsgpackCodec()
    ok = s.CommandWire(v=1, device="d", id=3, kind="push", value=20.0, duration=0.2)
    assert c.decode_command(c.dumps(ok), "d") == ok
    bad_kind = msgspec.structs.replace(ok, kind="launch")
    assert _reason(lambda: c.decode_command(c.dumps(bad_kind), "d")) == "invalid"
    nan_value = msgspec.structs.replace(ok, value=float("nan"))
    assert _reason(lambda: c.decode_command(c.dumps(nan_value), "d")) == "nonfinite"
    neg = msgspec.structs.replace(ok, duration=-1.0)
    assert _reason(lambda: c.decode_command(c.dumps(neg), "d")) == "invalid"


def test_state_with_wrong_joint_count_is_invalid():
    c = MsgpackCodec()
    wire = msgspec.msgpack.decode(c.encode_state(_state(), "d"))
    wire["q"] = np.zeros(11).tobytes()
    assert _reason(lambda: c.decode_state(msgspec.msgpack.encode(wire), "d")) == "invalid"
    wire["q"] = np.zeros(12).tobytes()
    wire["mode"] = "dancing"
    assert _reason(lambda: c.decode_state(msgspec.msgpack.encode(wire), "d")) == "invalid"


def test_unknown_codec_is_an_error():
    assert make_codec("json").name == "json"
    with pytest.raises(BridgeError, match="unknown codec"):
        make_codec("xml")
