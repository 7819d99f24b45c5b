"""``ddpc console``: the operator console (Viser) on the simulated stack, recorded to Rerun."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from ddpc import argtypes as at

HELP = "start the simulated exoskeleton, the planner and the web console (127.0.0.1)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="interface of the web console")
    p.add_argument("--port", type=at.port, default=8080,
                   help="web console port (next free if busy)")
    p.add_argument("--data", type=Path, default=None,
                   help="data folder (default: $EXO_DDPC_DATA or ./data)")  # fmt: skip
    p.add_argument("--speed", type=at.positive(), default=1.0, help="sim speed factor x real time")
    p.add_argument("--profile", default=None, help="initial user profile")
    p.add_argument("--rerun-port", type=at.port, default=None, help="also serve Rerun gRPC here")
    p.add_argument("--episode", type=at.positive(), default=12.0,
                   help="walking time of each collection episode [s]")  # fmt: skip
    p.add_argument("--planner-timeout", type=at.positive(), default=0.5,
                   help="planner heartbeat age after which the device stands [s]")  # fmt: skip
    p.add_argument("--fake", action="store_true", help="toy backend (no MuJoCo/planner)")
    p.add_argument("--duration", type=at.positive(), default=None,
                   help="exit after this many seconds")
    p.add_argument("--slow-exit", action="store_true",
                   help="return after shutdown instead of ending the process at once")  # fmt: skip


def _backend(args: argparse.Namespace):
    if args.fake:
        from console.fake_backend import FakeBackend

        return FakeBackend(speed=args.speed, data_dir=args.data / "fake")
    from console.stack_backend import StackBackend, StackConfig

    return StackBackend(
        StackConfig(
            data_dir=args.data, speed=args.speed, profile=args.profile,
            episode_s=args.episode, planner_timeout=args.planner_timeout,
        )
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from console.app import ConsoleApp, ConsoleConfig
    from console.recorder import Recorder, RecorderConfig
    from console.session import ConsoleSession

    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"warning: the console is exposed on {args.host}; anyone there can drive it",
              file=sys.stderr)  # fmt: skip
    from ddpc.store import default_root

    args.data = Path(args.data) if args.data is not None else default_root()
    session_id = time.strftime("session-%Y%m%d-%H%M%S")
    rrd = args.data / "sessions" / f"{session_id}.rrd"
    backend = _backend(args)
    from console.session_log import SessionLog

    user = backend.active_profile().name
    log = SessionLog(args.data)
    for r in log.recover(skip=session_id):
        print(f"history: {r.message}", flush=True)
    recorder = Recorder(RecorderConfig(rrd, session_id, args.rerun_port, user=user))
    log.begin(session_id, user, rrd)
    app = ConsoleApp(ConsoleSession(backend, recorder), ConsoleConfig(args.host, args.port))
    from console.latency import freeze_heap, lower_thread_priority

    freeze_heap()  # full GC passes would stall the state stream ~100 ms
    lower_thread_priority()  # the page and the recording yield to the device and planner
    print(f"console: {app.url}", flush=True)
    print(f"recording: {rrd}", flush=True)
    if args.rerun_port is not None:
        print(f"rerun: rerun+http://127.0.0.1:{args.rerun_port}/proxy", flush=True)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):  # SIGINT too: it may come as a signal only
        signal.signal(sig, lambda *_: done.set())
    try:
        done.wait(args.duration)
    finally:
        _shutdown(app, backend, recorder, log, rrd)
    if not args.slow_exit:
        from bridge.cli_support import exit_now

        exit_now(0)  # everything is closed; the interpreter's teardown would take seconds
    return 0


def _shutdown(app, backend, recorder, log, rrd) -> None:
    """Closes the page, both nodes and the recording, the slow parts side by side; the
    session's summary goes to its user's history."""
    t0 = time.monotonic()
    nodes = threading.Thread(target=backend.close, name="close-nodes")
    nodes.start()  # SIGTERM to both nodes at once; they end while the rest closes
    app.close()
    t_app = time.monotonic() - t0
    recorder.close()
    summary = recorder.summary()
    log.end(summary, rrd)
    t_rec = time.monotonic() - t0
    nodes.join(timeout=5.0)
    print(f"session metrics: {summary.metrics.as_dict()}", flush=True)
    print(f"history: {log.history.path(summary.info.user)}", flush=True)
    print(f"shutdown took {time.monotonic() - t0:.2f} s (page {t_app:.2f} s, recording "
          f"{t_rec:.2f} s)", flush=True)  # fmt: skip
