"""Zenoh plumbing shared by the nodes: publishers, callback subscribers with size and rate
limits, counted decoding, heartbeats and status, and an explicit close that undeclares
everything."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TypeVar

import zenoh

from bridge import schema as s
from bridge.codec import MsgpackCodec, make_codec
from bridge.keys import DeviceKeys
from bridge.limits import StreamLimit, TokenBucket
from bridge.liveness import Counters, new_boot_id
from bridge.signing import BootSigner
from core.errors import BridgeError

log = logging.getLogger("bridge.node_io")
T = TypeVar("T")


class NodeIO:
    """Publishers and subscribers of one node on a session it does not own.

    Args:
        session: Open Zenoh session (closed by its owner, after :meth:`close`).
        keys: The device's key expressions.
        node: This node's name (heartbeat/status keys).
        boot: This process start's boot id.
        codec: Message codec.
        counters: Where receive/drop counts go (``<stream>_rx``, ``<stream>_drop_<reason>``).
        signer: Signs every message this node publishes (its key's fingerprint is then
            ``boot``, see :mod:`bridge.signing`); None: unsigned.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: DeviceKeys,
        node: str,
        boot: str,
        codec: MsgpackCodec,
        counters: Counters,
        signer: BootSigner | None = None,
    ) -> None:
        if signer is not None and signer.boot != boot:
            raise BridgeError(f"boot id {boot!r} is not the signing key's {signer.boot!r}")
        self.session = session
        self.signer = signer
        self.keys = keys
        self.node = node
        self.boot = boot
        self.codec = codec
        self.counters = counters
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs: list[zenoh.Subscriber] = []
        self.publisher("heartbeat", keys.heartbeat(node), drop=True)
        self.publisher("status", keys.status(node), drop=True)

    @classmethod
    def for_node(
        cls,
        session: zenoh.Session,
        device_id: str,
        node: str,
        codec: str = "msgpack",
        sign: bool = False,
    ) -> NodeIO:
        """The I/O of one node process start: the device's keys, a new boot id, fresh counters
        and the named codec ("msgpack" or "json"); ``sign``: a new signing key whose
        fingerprint is the boot id (every message published signed)."""
        signer = BootSigner() if sign else None
        boot = signer.boot if signer is not None else new_boot_id()
        return cls(
            session, DeviceKeys(device_id), node, boot, make_codec(codec), Counters(), signer
        )

    def publisher(
        self, name: str, key: str, drop: bool, priority: zenoh.Priority | None = None
    ) -> None:
        """Declares publisher ``name`` on ``key`` (``drop``: never block when congested;
        ``priority``: Zenoh's, e.g. REAL_TIME for the E-STOP lane, which has its own transmit
        queue)."""
        cc = zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK
        kw = {} if priority is None else {"priority": priority}
        self._pubs[name] = self.session.declare_publisher(
            key, congestion_control=cc, express=True, **kw
        )

    def subscribe(
        self,
        key: str,
        stream: str,
        callback: Callable[..., None],
        limit: StreamLimit,
        attachment: bool = False,
    ) -> None:
        """Declares a callback subscriber that hands ``callback`` the payload bytes (and, with
        ``attachment``, the sample's attachment bytes or None: a signature, see
        :mod:`bridge.signing`).

        A sample larger than ``limit.max_bytes`` is dropped unread (``<stream>_drop_oversize``),
        one over the stream's rate is dropped undecoded (``<stream>_drop_rate``); exceptions in
        ``callback`` are counted (``callback_errors``) and logged, never raised into Zenoh.
        """
        bucket = TokenBucket(limit.rate, limit.burst)
        counters, max_bytes = self.counters, limit.max_bytes

        def guarded(sample: zenoh.Sample) -> None:
            try:
                payload = sample.payload
                if len(payload) > max_bytes:
                    counters.inc(f"{stream}_drop_oversize")
                    return
                if not bucket.take():
                    counters.inc(f"{stream}_drop_rate")
                    return
                if attachment:
                    att = sample.attachment
                    callback(payload.to_bytes(), None if att is None else att.to_bytes())
                else:
                    callback(payload.to_bytes())
            except Exception:  # a callback must never kill the Zenoh thread
                counters.inc("callback_errors")
                log.exception("callback on %s failed", key)

        self._subs.append(self.session.declare_subscriber(key, guarded))

    def decode(
        self,
        stream: str,
        fn: Callable[[bytes, str], T],
        data: bytes,
        on_reject: Callable[[str], None] | None = None,
    ) -> T | None:
        """Decodes ``data`` with ``fn``; a bad message is counted and dropped (None).

        ``on_reject`` gets the drop reason (e.g. to latch a NONFINITE fault).
        """
        try:
            msg = fn(data, self.keys.device_id)
        except BridgeError as exc:
            reason = exc.diagnostics.get("reason", "invalid")
            self.counters.inc(f"{stream}_drop_{reason}")
            if on_reject is not None:
                on_reject(reason)
            return None
        self.counters.inc(f"{stream}_rx")
        return msg

    def put(self, name: str, payload: bytes) -> None:
        """Publishes ``payload`` on publisher ``name`` (signed when the node signs)."""
        if self.signer is None:
            self._pubs[name].put(payload)
        else:
            self._pubs[name].put(payload, attachment=self.signer.attachment(payload))

    def ack(self, cid: int, ok: bool, message: str, pub: str = "ack") -> None:
        """Acknowledges command ``cid`` on publisher ``pub`` (declared by the node)."""
        wire = s.AckWire(
            v=s.SCHEMA_VERSION,
            device=self.keys.device_id,
            id=cid,
            ok=ok,
            message=message,
            node=self.node,
        )
        self.put(pub, self.codec.dumps(wire))

    def heartbeat(self, seq: int, t: float, mode: str, faults: int) -> None:
        """Publishes this node's heartbeat."""
        self.put(
            "heartbeat",
            self.codec.dumps(
                s.HeartbeatWire(
                    v=s.SCHEMA_VERSION,
                    device=self.keys.device_id,
                    node=self.node,
                    boot=self.boot,
                    seq=seq,
                    wall=time.time(),
                    t=t,
                    mode=mode,
                    faults=faults,
                )
            ),
        )

    def status(
        self,
        seq: int,
        t: float,
        mode: str,
        faults: int,
        counters: dict[str, int],
        info: dict[str, str],
        config: s.PlannerConfigWire | None = None,
    ) -> None:
        """Publishes this node's status with its counters (and a planner's configuration)."""
        self.put(
            "status",
            self.codec.dumps(
                s.StatusWire(
                    v=s.SCHEMA_VERSION,
                    device=self.keys.device_id,
                    node=self.node,
                    boot=self.boot,
                    seq=seq,
                    wall=time.time(),
                    t=t,
                    mode=mode,
                    faults=faults,
                    counters=counters,
                    info=info,
                    config=config,
                )
            ),
        )

    def close(self) -> None:
        """Undeclares every subscriber and publisher (idempotent)."""
        for sub in self._subs:
            sub.undeclare()
        for pub in self._pubs.values():
            _undeclare(pub)
        self._subs.clear()
        self._pubs.clear()


def _undeclare(pub: zenoh.Publisher, tries: int = 200) -> None:
    """Undeclares ``pub``, waiting out a put still running on a callback thread (an
    acknowledgement sent from a subscriber callback that began before its undeclare): zenoh
    refuses with "Already borrowed" until it returns."""
    for _ in range(tries - 1):
        try:
            pub.undeclare()
            return
        except RuntimeError as exc:
            if "borrowed" not in str(exc):
                raise
            time.sleep(0.005)
    pub.undeclare()
