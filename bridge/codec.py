"""Encoding and validated decoding of the wire schema.

Decoders never return a partially valid message: anything truncated, of another schema version,
of the wrong shape, non-finite, out of its enumeration or addressed to another device raises
:class:`core.errors.BridgeError` with ``reason`` one of :data:`REASONS`, so a node can count it
and drop it. :class:`MsgpackCodec` is the one the nodes use; :class:`JsonCodec` is a naive
stdlib-JSON variant with the same validation, kept for the benchmark comparison.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, TypeVar

import msgspec
import numpy as np

from bridge import schema as s
from core import planners
from core.errors import BridgeError, DataError
from core.types import ETA_DIM, MU_DIM, ExoState, PlanSegment

REASONS = ("malformed", "version", "invalid", "nonfinite", "foreign")
"""Why a message was dropped: undecodable, wrong version, bad shape/enum, non-finite, other
device."""

_F8 = np.dtype("<f8")
W = TypeVar("W", bound=msgspec.Struct)


@dataclass(frozen=True)
class DecodedPlan:
    """A validated plan segment with the planner metadata that travels with it."""

    segment: PlanSegment
    """The plan itself (stamp, seq, source and solver status inside)."""
    boot: str
    """Boot id of the planner process that produced it [-]."""
    solve_ms: float
    """Time the planner spent solving [ms]."""


def _bad(reason: str, message: str, **diag: Any) -> BridgeError:
    return BridgeError(message, reason=reason, **diag)


def _arr(buf: bytes, n: int, name: str) -> np.ndarray:
    if len(buf) != 8 * n:
        raise _bad("invalid", f"field {name} has {len(buf)} bytes, expected {8 * n}", field=name)
    a = np.frombuffer(buf, dtype=_F8)
    if not np.isfinite(a).all():
        raise _bad("nonfinite", f"field {name} contains non-finite values", field=name)
    return a


def _finite(name: str, *values: float) -> None:
    for x in values:
        if not math.isfinite(x):
            raise _bad("nonfinite", f"field {name} is not finite ({x})", field=name)


def _check(msg: Any, device: str | None) -> None:
    if msg.v != s.SCHEMA_VERSION:
        raise _bad("version", f"schema version {msg.v}, expected {s.SCHEMA_VERSION}", v=msg.v)
    if device is not None and msg.device != device:
        raise _bad("foreign", f"message for device {msg.device!r}, this is {device!r}")


def _enum(name: str, value: object, allowed: frozenset | tuple) -> None:
    if value not in allowed:
        raise _bad("invalid", f"{name} {value!r} not in {sorted(allowed)}", field=name)


class MsgpackCodec:
    """msgpack via msgspec: the codec of the nodes (about a microsecond per message)."""

    name = "msgpack"

    def __init__(self) -> None:
        self._enc = msgspec.msgpack.Encoder()
        self._probe = msgspec.msgpack.Decoder(s.VersionProbe)
        self._dec: dict[type, msgspec.msgpack.Decoder] = {}

    def dumps(self, wire: msgspec.Struct) -> bytes:
        """Serialises one wire struct."""
        return self._enc.encode(wire)

    def loads(self, data: bytes, typ: type[W]) -> W:
        """Parses bytes into ``typ``; raises BridgeError (malformed/version)."""
        dec = self._dec.get(typ)
        if dec is None:
            dec = self._dec[typ] = msgspec.msgpack.Decoder(typ)
        try:
            return dec.decode(data)
        except (msgspec.DecodeError, msgspec.ValidationError) as exc:
            self._raise_version_or_malformed(data, exc)
            raise AssertionError("unreachable") from exc

    def _raise_version_or_malformed(self, data: bytes, exc: Exception) -> None:
        try:
            v = self._probe.decode(data).v
        except (msgspec.DecodeError, msgspec.ValidationError):
            v = None
        if v is not None and v != s.SCHEMA_VERSION:
            raise _bad("version", f"schema version {v}, expected {s.SCHEMA_VERSION}", v=v)
        raise _bad("malformed", f"undecodable message: {exc}") from exc

    # -- state -------------------------------------------------------------------------------
    def encode_state(self, st: ExoState, device: str) -> bytes:
        """Serialises an ExoState of ``device``."""
        return self.dumps(
            s.StateWire(
                v=s.SCHEMA_VERSION,
                device=device,
                t=float(st.t),
                seq=int(st.seq),
                stance=int(st.stance),
                phase=float(st.phase),
                step_index=int(st.step_index),
                eta=np.asarray(st.eta, _F8).tobytes(),
                mu=np.asarray(st.mu, _F8).tobytes(),
                com=np.asarray(st.com, _F8).tobytes(),
                cop=np.asarray(st.cop, _F8).tobytes(),
                foot_l=np.asarray(st.foot_l, _F8).tobytes(),
                foot_r=np.asarray(st.foot_r, _F8).tobytes(),
                force_l=float(st.force_l),
                force_r=float(st.force_r),
                base=np.asarray(st.base, _F8).tobytes(),
                q=np.asarray(st.q, _F8).tobytes(),
                qd=np.asarray(st.qd, _F8).tobytes(),
                tau=np.asarray(st.tau, _F8).tobytes(),
                faults=int(st.faults),
                mode=str(st.mode),
            )
        )

    def decode_state(self, data: bytes, device: str | None = None) -> ExoState:
        """Validated ExoState; raises BridgeError with a ``reason``."""
        w = self.loads(data, s.StateWire)
        _check(w, device)
        _finite("t/phase/forces", w.t, w.phase, w.force_l, w.force_r)
        _enum("stance", w.stance, (0, 1))
        _enum("mode", w.mode, s.MODES)
        if w.seq < 0 or w.step_index < 0 or w.faults < 0:
            raise _bad("invalid", "seq, step_index and faults must be >= 0")
        arrays = {k: _arr(getattr(w, k), n, k) for k, n in s.StateWire.ARRAYS.items()}
        return ExoState(
            t=w.t,
            seq=w.seq,
            stance=w.stance,
            phase=w.phase,
            step_index=w.step_index,
            force_l=w.force_l,
            force_r=w.force_r,
            faults=w.faults,
            mode=w.mode,
            **arrays,
        )

    # -- plan --------------------------------------------------------------------------------
    def encode_plan(self, seg: PlanSegment, device: str, boot: str, solve_ms: float) -> bytes:
        """Serialises a plan segment of ``device`` from planner process ``boot``."""
        return self.dumps(
            s.PlanWire(
                v=s.SCHEMA_VERSION,
                device=device,
                seq=int(seg.seq),
                stamp=float(seg.stamp),
                t0=float(seg.t0),
                dt=float(seg.dt),
                n=seg.n,
                stance=int(seg.stance),
                eta=np.ascontiguousarray(seg.eta, _F8).tobytes(),
                mu=np.ascontiguousarray(seg.mu, _F8).tobytes(),
                source=seg.source,
                status=seg.status,
                boot=boot,
                solve_ms=float(solve_ms),
            )
        )

    def decode_plan(self, data: bytes, device: str | None = None) -> DecodedPlan:
        """Validated plan; raises BridgeError with a ``reason``."""
        w = self.loads(data, s.PlanWire)
        _check(w, device)
        _finite("stamp/t0/dt/solve_ms", w.stamp, w.t0, w.dt, w.solve_ms)
        if not 1 <= w.n <= s.MAX_PLAN_POINTS or w.dt <= 0 or w.seq < 0:
            raise _bad("invalid", f"plan n={w.n}, dt={w.dt}, seq={w.seq} out of range")
        _enum("stance", w.stance, (0, 1))
        if not planners.known(w.source):
            _enum("source", w.source, s.plan_sources())
        eta = _arr(w.eta, w.n * ETA_DIM, "eta").reshape(w.n, ETA_DIM)
        mu = _arr(w.mu, w.n * MU_DIM, "mu").reshape(w.n, MU_DIM)
        try:
            seg = PlanSegment(
                t0=w.t0,
                dt=w.dt,
                eta=eta,
                mu=mu,
                source=w.source,
                status=w.status,
                seq=w.seq,
                stamp=w.stamp,
                stance=w.stance,
            )
        except DataError as exc:
            raise _bad("invalid", exc.message) from exc
        return DecodedPlan(segment=seg, boot=w.boot, solve_ms=w.solve_ms)

    # -- commands, acks, heartbeats, status --------------------------------------------------
    def decode_command(self, data: bytes, device: str | None = None) -> s.CommandWire:
        """Validated command; raises BridgeError with a ``reason``."""
        w = self.loads(data, s.CommandWire)
        _check(w, device)
        _enum("kind", w.kind, s.COMMAND_KINDS)
        _finite("value/duration/direction", w.value, w.duration, *w.direction)
        if w.id < 0 or w.duration < 0:
            raise _bad("invalid", f"command id {w.id} and duration {w.duration} must be >= 0")
        return w

    def decode_planner_command(
        self, data: bytes, device: str | None = None
    ) -> s.PlannerCommandWire:
        """Validated planner setting (finite numbers, id >= 0, a kind name)."""
        w = self.loads(data, s.PlannerCommandWire)
        _check(w, device)
        if w.id < 0 or not w.kind.isidentifier():
            raise _bad("invalid", f"planner command id {w.id} / kind {w.kind!r} invalid")
        for key, val in w.args.items():
            vals = val if isinstance(val, list) else [val]
            nums = [x for x in vals if isinstance(x, float)]
            if nums:
                _finite(f"args.{key}", *nums)
        return w

    def decode_ack(self, data: bytes, device: str | None = None) -> s.AckWire:
        """Validated acknowledgement."""
        w = self.loads(data, s.AckWire)
        _check(w, device)
        return w

    def decode_heartbeat(self, data: bytes, device: str | None = None) -> s.HeartbeatWire:
        """Validated heartbeat."""
        w = self.loads(data, s.HeartbeatWire)
        _check(w, device)
        _finite("wall/t", w.wall, w.t)
        _enum("mode", w.mode, s.MODES | {"planning", "console"})
        return w

    def decode_status(self, data: bytes, device: str | None = None) -> s.StatusWire:
        """Validated status."""
        w = self.loads(data, s.StatusWire)
        _check(w, device)
        _finite("wall/t", w.wall, w.t)
        return w


class JsonCodec(MsgpackCodec):
    """Naive variant: stdlib JSON text with arrays as lists of floats (benchmark baseline)."""

    name = "json"

    def dumps(self, wire: msgspec.Struct) -> bytes:
        d = msgspec.structs.asdict(wire)
        for k, val in d.items():
            if isinstance(val, bytes):
                d[k] = np.frombuffer(val, dtype=_F8).tolist()
        return json.dumps(d).encode()

    def loads(self, data: bytes, typ: type[W]) -> W:
        try:
            d = json.loads(data)
            if not isinstance(d, dict):
                raise ValueError("not an object")
            if d.get("v") != s.SCHEMA_VERSION and isinstance(d.get("v"), int):
                raise _bad("version", f"schema version {d['v']}, expected {s.SCHEMA_VERSION}")
            for f in msgspec.structs.fields(typ):
                if f.type is bytes and isinstance(d.get(f.name), list):
                    d[f.name] = np.asarray(d[f.name], dtype=_F8).tobytes()
            return msgspec.convert(d, typ)
        except (ValueError, TypeError, msgspec.ValidationError) as exc:
            if isinstance(exc, BridgeError):
                raise
            raise _bad("malformed", f"undecodable message: {exc}") from exc


def make_codec(name: str) -> MsgpackCodec:
    """``"msgpack"`` (default for nodes) or ``"json"`` (naive baseline)."""
    if name == "msgpack":
        return MsgpackCodec()
    if name == "json":
        return JsonCodec()
    raise BridgeError(f"unknown codec {name!r}; use 'msgpack' or 'json'", codec=name)
