"""``ddpc console``: the operator console (Viser) on the simulated stack, recorded to Rerun."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from ddpc import argtypes as at
from sim.plant_names import add_plant_argument

HELP = "start the simulated exoskeleton, the planner and the web console (127.0.0.1)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="interface of the web console")
    p.add_argument("--port", type=at.port, default=8080,
                   help="web console port (next free if busy)")
    p.add_argument("--data", type=Path, default=None,
                   help="data folder (default: $EXO_DDPC_DATA or ./data)")  # fmt: skip
    p.add_argument("--speed", type=at.positive(), default=1.0, help="sim speed factor x real time")
    p.add_argument("--profile", default=None, help="initial user profile")
    add_plant_argument(p)
    p.add_argument("--rerun-port", type=at.port, default=None, help="also serve Rerun gRPC here")
    p.add_argument("--episode", type=at.positive(), default=12.0,
                   help="walking time of each collection episode [s]")  # fmt: skip
    p.add_argument("--planner-timeout", type=at.positive(), default=1.0,
                   help="planner heartbeat age after which the device stands [s]")  # fmt: skip
    p.add_argument("--fake", action="store_true", help="toy backend (no MuJoCo/planner)")
    p.add_argument("--duration", type=at.positive(), default=None,
                   help="exit after this many seconds")
    p.add_argument("--slow-exit", action="store_true",
                   help="return after shutdown instead of ending the process at once")  # fmt: skip
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="load this user's preset at start (shows what it changes)")  # fmt: skip
    p.add_argument("--clinician-port", type=at.port, default=None,
                   help="port of the clinician's page (default: --port + 1)")  # fmt: skip


def _new_session(folder: Path) -> tuple[str, Path]:
    """A session id named by the start time, and its recording: ``-2``, ``-3``, ... added
    when a session of the same second exists (a console restarted at once after a kill
    would otherwise skip the killed session's recovery and overwrite its recording)."""
    stem = time.strftime("session-%Y%m%d-%H%M%S")
    session, k = stem, 1
    while (folder / f"{session}.rrd").exists() or (folder / f"{session}.open").exists():
        k += 1
        session = f"{stem}-{k}"
    return session, folder / f"{session}.rrd"


def _backend(args: argparse.Namespace):
    if args.fake:
        from console.fake_backend import FakeBackend

        return FakeBackend(speed=args.speed, data_dir=args.data / "fake")
    from console.stack_backend import StackBackend, StackConfig

    return StackBackend(
        StackConfig(
            data_dir=args.data, speed=args.speed, profile=args.profile,
            episode_s=args.episode, planner_timeout=args.planner_timeout, plant=args.plant,
        )
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from console.app import ConsoleApp, ConsoleConfig
    from console.recorder import Recorder, RecorderConfig
    from console.session import ConsoleSession

    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"warning: the console is exposed on {args.host}; anyone there can drive it",
              file=sys.stderr)  # fmt: skip
    from store.folder import default_root

    args.data = Path(args.data) if args.data is not None else default_root()
    session_id, rrd = _new_session(args.data / "sessions")
    from console.clinician import ClinicianApp, ClinicianConfig
    from console.session_log import SessionLog
    from store.names import check_name

    if args.preset is not None:
        check_name(args.preset, "preset")  # before anything starts
    backend = _backend(args)
    user = args.preset or backend.active_profile().name
    log = SessionLog(args.data)
    for r in log.recover(skip=session_id):
        print(f"history: {r.message}", flush=True)
    recorder = Recorder(RecorderConfig(rrd, session_id, args.rerun_port, user=user))
    log.begin(session_id, user, rrd)
    session = ConsoleSession(backend, recorder)
    if args.preset is not None and not _load_preset(session, args):
        _shutdown([], backend, recorder, log, rrd)
        return 2
    app = ConsoleApp(session, ConsoleConfig(args.host, args.port, data_dir=args.data))
    clinician = ClinicianApp(session, ClinicianConfig(
        args.host, args.clinician_port or app.port + 1))  # fmt: skip
    from console.latency import freeze_heap, lower_thread_priority

    freeze_heap()  # full GC passes would stall the state stream ~100 ms
    lower_thread_priority()  # the page and the recording yield to the device and planner
    print(f"console: {app.url}", flush=True)
    print(f"clinician: {clinician.url}", flush=True)
    print(f"recording: {rrd}", flush=True)
    if args.rerun_port is not None:
        print(f"rerun: rerun+http://127.0.0.1:{args.rerun_port}/proxy", flush=True)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):  # SIGINT too: it may come as a signal only
        signal.signal(sig, lambda *_: done.set())
    try:
        done.wait(args.duration)
    finally:
        _shutdown([clinician, app], backend, recorder, log, rrd)
    if not args.slow_exit:
        from bridge.cli_support import exit_now

        exit_now(0)  # everything is closed; the interpreter's teardown would take seconds
    return 0


def _load_preset(session, args: argparse.Namespace) -> bool:
    """Loads ``--preset``: prints what it changes, then applies it (False: refused)."""
    from console import presets as cp
    from core.errors import DdpcError
    from store.presets import PresetStore

    try:
        plan = cp.plan_load(PresetStore(args.data), args.preset, session.backend)
    except DdpcError as exc:
        print(f"ddpc console: error: {exc.message}", file=sys.stderr)
        return False
    print(plan.text().replace("**", ""), flush=True)
    for r in cp.apply(session, plan):
        print(f"preset: {'OK' if r.ok else 'REFUSED'}: {r.message}", flush=True)
        if not r.ok:
            return False
    return True


def _shutdown(pages, backend, recorder, log, rrd) -> None:
    """Closes the pages, both nodes and the recording, the slow parts side by side; the
    session's summary goes to its user's history."""
    from console.summary import format_table

    t0 = time.monotonic()
    nodes = threading.Thread(target=backend.close, name="close-nodes")
    nodes.start()  # SIGTERM to both nodes at once; they end while the rest closes
    for page in pages:
        page.close()
    t_app = time.monotonic() - t0
    recorder.close()
    summary = recorder.summary()
    log.end(summary, rrd)
    t_rec = time.monotonic() - t0
    nodes.join(timeout=5.0)
    print(format_table([summary]), flush=True)
    print(f"session metrics: {summary.metrics.as_dict()}", flush=True)
    print(f"history: {log.history.path(summary.info.user)}", flush=True)
    print(f"shutdown took {time.monotonic() - t0:.2f} s (page {t_app:.2f} s, recording "
          f"{t_rec:.2f} s)", flush=True)  # fmt: skip
