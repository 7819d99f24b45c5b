"""Zenoh session configuration: loopback-only peer by default, router/remote/file on request.

The default is a peer that scouts nothing (multicast and gossip off) and listens only where it
is told (``tls/127.0.0.1:PORT`` with an identity, ``tcp/...`` without); the connecting side
listens nowhere. A JSON5 config file (``SessionConfig.config_file``) is loaded first and the
explicit options are applied on top, so TLS (``transport/link/tls/...``), user/password
(``transport/auth/usrpwd``) and access control (``access_control``) can come from that file.

Authentication: with an :class:`~bridge.credentials.Identity` (``SessionConfig.identity``, what
``ddpc sim``/``ddpc planner``/``ddpc console`` use by default) the session is mutual TLS with
that certificate, every endpoint must be ``tls/`` (a ``tcp/`` one is refused, never silently
left in clear) and the role policy of :mod:`bridge.access` is enforced (unless the config file
brings its own ``access_control``). Without one the session is plain TCP, for in-process tests
and an explicit ``--auth none``; :func:`insecurity` says why a config is not authenticated.
Anything that listens beyond loopback, or multicast scouting, is reported by :func:`exposure`
and logged as a warning on open.

Transmit queue: every bridge stream is published *express* (each message closes its batch and
goes out at once, the low-latency choice), so a priority's transmit queue holds as many
messages as it has batches. Zenoh's default of 2 batches means that a transmit thread kept off
the CPU for about 2 ms (routine on a loaded 2-core machine) fills the queue, and a DROP
publisher then waits ``wait_before_drop`` (1 ms) and discards the sample: that was the state
stream's loss on loopback. The bridge therefore raises the data queue to
:data:`TX_QUEUE_BATCHES` batches (about 16 ms of a 1 kHz stream); a publish still never waits
longer than ``wait_before_drop``, so a slow or frozen subscriber costs the 1 kHz loop at most
1 ms once, then samples are dropped at once until the queue drains.

Message size: the transport reassembles a message of at most
:data:`bridge.limits.MAX_MESSAGE_BYTES` (Zenoh's default is 1 GiB, which one peer could make
a node buffer); a bigger one is discarded by Zenoh before any bridge code sees it (a config
file that sets another ``transport/link/rx/max_message_size`` than Zenoh's default keeps it).
Zenoh 1.10 enforces it loosely: probed on loopback with 1 MiB set, messages of 2-5 MB still
arrived while 9 MB and more were discarded (with the default all did); the per-stream limits
of :mod:`bridge.limits` then drop what got through unread.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from bridge.access import policy, tls_section
from bridge.credentials import Identity
from bridge.limits import MAX_MESSAGE_BYTES
from core.errors import ConfigError

log = logging.getLogger("bridge.session")

DEFAULT_PORT = 7447
"""Port the device node listens on by default [-]."""

ZENOH_MAX_MESSAGE_BYTES = 1 << 30
"""Zenoh's default ``transport/link/rx/max_message_size`` [bytes]."""
TX_QUEUE_BATCHES = 16
"""Batches in the transmit queue of the data priority (Zenoh's default is 2) [-]."""


@dataclass(frozen=True)
class SessionConfig:
    """How to open a Zenoh session."""

    mode: str | None = None
    """Zenoh mode: "peer" or "client" (client needs a router in ``connect``); None: the
    config file's, else "peer"."""
    listen: tuple[str, ...] = ()
    """Endpoints to listen on, e.g. ("tcp/127.0.0.1:7447",); empty listens nowhere."""
    connect: tuple[str, ...] = ()
    """Endpoints to connect to (a peer or a router), e.g. ("tcp/10.0.0.2:7447",)."""
    config_file: str | None = None
    """Optional Zenoh JSON5 config loaded first (TLS, auth, access control) [path]."""
    multicast: bool = False
    """Enable multicast scouting (off by default: it reaches the whole LAN); with a config
    file, False leaves the file's setting."""
    tx_queue: int | None = None
    """Batches in the data priority's transmit queue [-]; None: :data:`TX_QUEUE_BATCHES`
    without a config file, the file's (or Zenoh's) setting with one."""
    identity: Identity | None = None
    """Mutual-TLS identity of this node (every endpoint ``tls/``, the role policy of
    :mod:`bridge.access` enforced); None: the config file's security, or none."""
    forwarders: tuple[str, ...] = ()
    """Certificate common names, beside the device's, trusted to pass on any stream (a zenohd
    router between the nodes) [-]."""

    def __post_init__(self) -> None:
        if self.mode not in (None, "peer", "client"):
            raise ConfigError(f"zenoh mode {self.mode!r} invalid; use 'peer' or 'client'")
        if self.mode == "client" and not self.connect and self.config_file is None:
            raise ConfigError("zenoh client mode needs a router endpoint in connect")
        for ep in (*self.listen, *self.connect):
            if "/" not in ep:
                raise ConfigError(f"zenoh endpoint {ep!r} must look like 'tcp/HOST:PORT'")
        if self.tx_queue is not None and not 1 <= self.tx_queue <= 64:
            raise ConfigError(f"tx_queue {self.tx_queue} batches outside [1, 64]")
        if self.config_file is not None and not Path(self.config_file).is_file():
            raise ConfigError(f"zenoh config file {self.config_file} does not exist")


def loopback(port: int, identity: Identity | None = None) -> str:
    """The loopback endpoint of ``port``: ``tls/127.0.0.1:port`` with an identity, else tcp."""
    return f"{'tls' if identity is not None else 'tcp'}/127.0.0.1:{port}"


def listener(port: int = DEFAULT_PORT, identity: Identity | None = None) -> SessionConfig:
    """Loopback peer listening on ``port`` (TLS with ``identity``)."""
    return SessionConfig(listen=(loopback(port, identity),), identity=identity)


def connector(
    port: int = DEFAULT_PORT, identity: Identity | None = None, mode: str | None = None
) -> SessionConfig:
    """Loopback peer (or client) connecting to ``port`` and listening nowhere."""
    return SessionConfig(mode=mode, connect=(loopback(port, identity),), identity=identity)


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now (zenoh endpoints do not support port 0)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _from_file(path: str) -> zenoh.Config:
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        raise ConfigError(f"zenoh config file {path} is invalid: {exc}", path=path) from exc


def build_config(cfg: SessionConfig) -> zenoh.Config:
    """The zenoh.Config for ``cfg`` (file first, explicit options on top)."""
    zc = _from_file(cfg.config_file) if cfg.config_file else zenoh.Config()
    if cfg.mode is not None or cfg.config_file is None:
        zc.insert_json5("mode", json.dumps(cfg.mode or "peer"))
    if cfg.multicast or cfg.config_file is None:
        zc.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast))
    if cfg.config_file is None or cfg.listen:
        zc.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    if cfg.config_file is None or cfg.connect:
        zc.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if cfg.config_file is None:
        zc.insert_json5("scouting/gossip/enabled", "false")
    queue = cfg.tx_queue if cfg.tx_queue is not None or cfg.config_file else TX_QUEUE_BATCHES
    if queue is not None:
        zc.insert_json5("transport/link/tx/queue/size/data", json.dumps(queue))
    rx_max = "transport/link/rx/max_message_size"
    if json.loads(zc.get_json(rx_max)) == ZENOH_MAX_MESSAGE_BYTES:  # a file's own value stays
        zc.insert_json5(rx_max, json.dumps(MAX_MESSAGE_BYTES))
    if cfg.identity is not None:
        _secure(zc, cfg.identity, cfg.forwarders)
    return zc


ENCRYPTED = ("tls/", "quic/")
"""Endpoint protocols that carry the node certificates [-]."""


def _secure(zc: zenoh.Config, identity: Identity, forwarders: tuple[str, ...]) -> None:
    """Mutual TLS with ``identity``; the role policy unless the file has its own; refuses any
    endpoint that would carry the session in clear."""
    mode = json.loads(zc.get_json("mode")) or "peer"
    plain = [
        ep
        for ep in (*_listen_endpoints(zc, mode), *_endpoints(zc, "connect", mode))
        if not ep.startswith(ENCRYPTED)
    ]
    if plain:
        raise ConfigError(
            f"endpoint(s) {', '.join(plain)} would carry this authenticated session in clear; "
            "use tls/HOST:PORT (or --auth none for an unauthenticated session)",
            endpoints=plain,
        )
    zc.insert_json5("transport/link/tls", json.dumps(tls_section(identity)))
    if not json.loads(zc.get_json("access_control/enabled")):
        zc.insert_json5("access_control", json.dumps(policy(forwarders=forwarders)))


def file_security(path: str) -> bool:
    """Whether a Zenoh config file sets up TLS certificates or user/password itself."""
    zc = _from_file(path)
    tls = json.loads(zc.get_json("transport/link/tls"))
    usr = json.loads(zc.get_json("transport/auth/usrpwd"))
    keys = ("root_ca_certificate", "listen_certificate", "connect_certificate")
    return any(tls.get(k) for k in keys) or bool(usr.get("user") or usr.get("dictionary_file"))


def insecurity(zc: zenoh.Config) -> tuple[str, ...]:
    """Why this config lets an unauthenticated process on the network in (empty if none)."""
    mode = json.loads(zc.get_json("mode")) or "peer"
    eps = (*_listen_endpoints(zc, mode), *_endpoints(zc, "connect", mode))
    out = [f"{ep} is not encrypted" for ep in eps if not ep.startswith(ENCRYPTED)]
    tls = json.loads(zc.get_json("transport/link/tls"))
    usr = json.loads(zc.get_json("transport/auth/usrpwd"))
    tls_eps = [ep for ep in eps if ep.startswith(ENCRYPTED)]
    if tls_eps and not tls.get("enable_mtls") and not usr.get("dictionary_file"):
        out.append("TLS without client certificates (enable_mtls) nor user/password")
    if not json.loads(zc.get_json("access_control/enabled")):
        out.append("no access control: any connected peer may publish plans and commands")
    return tuple(out)


def _host(endpoint: str) -> str:
    addr = endpoint.split("/", 1)[1].split("#", 1)[0]
    host = addr.rsplit(":", 1)[0] if ":" in addr else addr
    return host.strip("[]")


def is_loopback(endpoint: str) -> bool:
    """Whether a ``proto/host:port`` endpoint binds loopback only (unix sockets count)."""
    if endpoint.startswith(("unixsock-stream/", "unixpipe/")):
        return True
    host = _host(endpoint)
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name may resolve anywhere


def _endpoints(zc: zenoh.Config, which: str, mode: str) -> list[str]:
    raw = json.loads(zc.get_json(f"{which}/endpoints"))
    if isinstance(raw, dict):
        raw = raw.get(mode, [])
    return [str(e) for e in raw or []]


def _listen_endpoints(zc: zenoh.Config, mode: str) -> list[str]:
    return _endpoints(zc, "listen", mode)


def exposure(zc: zenoh.Config) -> tuple[str, ...]:
    """Human-readable reasons why this config is reachable beyond loopback (empty if none)."""
    mode = json.loads(zc.get_json("mode")) or "peer"
    out = [f"listens on {ep}" for ep in _listen_endpoints(zc, mode) if not is_loopback(ep)]
    multicast = json.loads(zc.get_json("scouting/multicast/enabled"))
    if multicast is None or multicast:
        out.append("multicast scouting is enabled")
    return tuple(out)


def open_session(cfg: SessionConfig, wait: float = 0.0) -> zenoh.Session:
    """Opens a session for ``cfg``; warns when anything is exposed beyond loopback.

    Args:
        cfg: What to open.
        wait: Keep retrying this long when the endpoint is not up yet (client mode fails at
            once without a reachable router/peer; peer mode retries by itself) [s].

    The caller closes it (``session.close()`` or ``with open_session(...) as s:``).
    """
    zc = build_config(cfg)
    for reason in exposure(zc):
        log.warning("zenoh session exposed beyond loopback: %s", reason)
    deadline = time.monotonic() + wait
    while True:
        try:
            return zenoh.open(zc)
        except zenoh.ZError as exc:
            if time.monotonic() >= deadline:
                raise ConfigError(
                    f"cannot open zenoh session ({exc}); check endpoints/port or start the "
                    "node that listens first"
                ) from exc
            time.sleep(0.1)
            zc = build_config(cfg)  # a Config is consumed by zenoh.open
