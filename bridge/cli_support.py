"""Command-line plumbing shared by ``ddpc sim`` and ``ddpc planner``: Zenoh session flags and
a stop event set by SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

from bridge.session import DEFAULT_PORT, TX_QUEUE_BATCHES, SessionConfig


def add_session_arguments(p: argparse.ArgumentParser, listens: bool) -> None:
    """Adds --listen/--connect/--port/--mode/--zenoh-config/--tx-queue/--multicast.

    Args:
        p: The subcommand's parser.
        listens: True for the node that listens by default (the device), False for the one
            that connects (the planner).
    """
    loop = f"tcp/127.0.0.1:{DEFAULT_PORT}"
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
    p.set_defaults(_listens=listens)


def session_config(args: argparse.Namespace) -> SessionConfig:
    """The SessionConfig the flags describe."""
    loop = (f"tcp/127.0.0.1:{args.port}",)
    listen, connect = args.listen, args.connect
    if listen is None:
        listen = loop if args._listens and not args.zenoh_config and not connect else ()
    if connect is None:
        connect = () if args._listens or args.zenoh_config or listen else loop
    return SessionConfig(
        mode=args.mode,
        listen=tuple(listen),
        connect=tuple(connect),
        config_file=args.zenoh_config,
        multicast=args.multicast,
        tx_queue=args.tx_queue,
    )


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
