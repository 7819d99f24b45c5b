"""Command-line plumbing shared by ``ddpc sim`` and ``ddpc planner``: Zenoh session flags
(endpoints and authentication), the process start-up (logging, GIL hand-over, a stop event set
by SIGINT/SIGTERM), the JSON report and the fast exit after a clean shutdown.

Authentication (``--auth``): ``tls`` (the default) is mutual TLS with this node's certificate
from ``--tls-dir`` (``<data>/tls``, generated on first use) and the role policy of
:mod:`bridge.access`, on top of a ``--zenoh-config`` file's endpoints; ``config`` (the default
when that file brings its own TLS or user/password) takes the file's security as it is, with a
warning for what it leaves open; ``none`` is plain TCP, with a warning.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from bridge.credentials import CertificateFolder, default_tls_dir
from bridge.session import DEFAULT_PORT, TX_QUEUE_BATCHES, SessionConfig, loopback

log = logging.getLogger("bridge.cli")
AUTH_MODES = ("tls", "config", "none")


def add_session_arguments(p: argparse.ArgumentParser, listens: bool) -> None:
    """Adds --listen/--connect/--port/--mode/--zenoh-config/--tx-queue/--multicast and
    --auth/--tls-dir.

    Args:
        p: The subcommand's parser.
        listens: True for the node that listens by default (the device), False for the one
            that connects (the planner).
    """
    loop = f"tls/127.0.0.1:{DEFAULT_PORT}"
    g = p.add_argument_group("zenoh")
    g.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"endpoint to listen on (repeatable); default {loop if listens else 'none'}",
    )
    g.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"peer or router endpoint to connect to; default {'none' if listens else loop}",
    )
    g.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help="loopback port of the default endpoint"
    )
    g.add_argument(
        "--mode",
        choices=("peer", "client"),
        default=None,
        help="zenoh mode (client: through a router given in --connect); default peer, or "
        "the config file's",
    )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="zenoh JSON5 config (TLS, auth, access control); flags apply on top",
    )
    g.add_argument(
        "--tx-queue",
        type=int,
        default=None,
        metavar="BATCHES",
        help=f"batches in the data transmit queue (default {TX_QUEUE_BATCHES}, or the config "
        "file's; zenoh's own default is 2)",
    )
    g.add_argument(
        "--multicast",
        action="store_true",
        help="enable multicast scouting (reaches the LAN; off by default)",
    )
    g.add_argument(
        "--auth",
        choices=AUTH_MODES,
        default=None,
        help="tls: mutual TLS with this node's certificate from --tls-dir and the role access "
        "policy (default); config: the --zenoh-config file's own security (default when the "
        "file sets TLS or user/password); none: plain TCP, anyone on the machine can read "
        "and drive (warns)",
    )
    g.add_argument(
        "--tls-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="node credentials (CA, certificates, keys; created on first use); default "
        "$EXO_DDPC_DATA/tls or ./data/tls",
    )
    g.add_argument(
        "--forwarder",
        action="append",
        default=[],
        metavar="CN",
        help="certificate common name of a zenohd router trusted to forward every stream "
        "(repeatable; docs/provisioning.md)",
    )
    p.set_defaults(_listens=listens)


def auth_mode(args: argparse.Namespace) -> str:
    """The --auth in force: as given, else "config" for a --zenoh-config file with its own
    security, else "tls"."""
    if args.auth:
        return args.auth
    from bridge.session import file_security

    return "config" if args.zenoh_config and file_security(args.zenoh_config) else "tls"


def session_config(args: argparse.Namespace, role: str) -> SessionConfig:
    """The SessionConfig the flags describe for a node of ``role`` (device, planner).

    Raises:
        ConfigError: --auth config without a file, credentials missing or not private, or an
            endpoint that is not TLS under --auth tls.
    """
    from core.errors import ConfigError

    auth = auth_mode(args)
    identity = None
    if auth == "config" and not args.zenoh_config:
        raise ConfigError("--auth config needs --zenoh-config FILE")
    if auth == "tls":
        identity = CertificateFolder(args.tls_dir or default_tls_dir()).identity(role)
    elif auth == "none":
        log.warning(
            "zenoh session NOT authenticated (--auth none): any process on this machine can "
            "read the state stream and send commands and plans"
        )
    loop = (loopback(args.port, identity),)
    listen, connect = args.listen, args.connect
    if listen is None:
        listen = loop if args._listens and not args.zenoh_config and not connect else ()
    if connect is None:
        connect = () if args._listens or args.zenoh_config or listen else loop
    cfg = SessionConfig(
        mode=args.mode,
        listen=tuple(listen),
        connect=tuple(connect),
        config_file=args.zenoh_config,
        multicast=args.multicast,
        tx_queue=args.tx_queue,
        identity=identity,
        forwarders=tuple(args.forwarder),
    )
    if auth == "config":
        from bridge.session import build_config, insecurity

        for reason in insecurity(build_config(cfg)):
            log.warning("zenoh config %s is not authenticated: %s", args.zenoh_config, reason)
    return cfg


def start_node_process() -> threading.Event:
    """Start-up of a node process: INFO logging to stderr (Zenoh's at ERROR unless $RUST_LOG
    says more), a 0.5 ms GIL switch interval (Zenoh callbacks get the GIL within 0.5 ms, not
    5 ms) and the stop event of :func:`stop_on_signals` (call from the main thread)."""
    import zenoh

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    # Zenoh's own errors to stderr; RUST_LOG=zenoh_link_tls=warn shows refused handshakes
    zenoh.init_log_from_env_or("error")
    sys.setswitchinterval(0.0005)
    return stop_on_signals()


def freeze_heap(gen0: int = 50_000) -> None:
    """Moves everything alive after start-up out of the garbage collector's reach.

    A full collection walks every object: after importing MuJoCo, Pinocchio and the planners
    that is 100-200 ms of CPU (measured), seconds of wall time on a loaded machine, with the
    GIL held, so the heartbeat thread misses its beats and a peer latches PLANNER_LOST. Call
    it once the node is built; young collections then only walk what came since.
    """
    import gc

    gc.collect()
    gc.freeze()
    _, g1, g2 = gc.get_threshold()
    gc.set_threshold(gen0, g1, g2)


def write_report(path: str, report: dict) -> None:
    """Writes a node's JSON report atomically (never a half-written file for a reader)."""
    from sim.atomic import write_text_atomic

    write_text_atomic(path, json.dumps(report))


def finish_node_process(slow_exit: bool) -> int:
    """After the session is closed: ends the process at once (:func:`exit_now`) unless
    ``slow_exit``; returns the exit code 0 otherwise."""
    logging.getLogger("ddpc").info("session closed")
    if not slow_exit:
        exit_now(0)
    return 0


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM (call from the main thread)."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        if not stop.is_set():
            logging.getLogger("bridge.cli").info("signal %d: shutting down", signum)
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def exit_now(code: int) -> None:
    """Ends the process at once after a clean shutdown (session closed, report written).

    The interpreter's own teardown of MuJoCo, Pinocchio and Zenoh's runtime threads takes
    1-2 s more on a loaded machine, past the 2 s shutdown budget; nothing is left to flush.
    """
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
