"""``ddpc sim``: the exoskeleton node (simulated plant + low-level controller) on Zenoh."""

from __future__ import annotations

import argparse
import sys
import threading
import time

from sim.plant_names import add_plant_argument

HELP = "run the simulated exoskeleton as a Zenoh node (state 1 kHz, plans in, commands in)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from bridge.cli_support import add_session_arguments
    from ddpc import argtypes as at

    p.add_argument("--device-id", default="exo1", help="device id (namespaces every key)")
    p.add_argument("--profile", default=None, help="user profile name or TOML path")
    add_plant_argument(p)
    p.add_argument(
        "--standalone",
        action="store_true",
        help="no planner: walk the nominal reference, do not watch a planner",
    )
    p.add_argument(
        "--speed",
        type=at.positive(allow_inf=True),
        default=1.0,
        help="wall-clock pacing factor (1.0 = real time; inf = unpaced)",
    )
    p.add_argument(
        "--decimation", type=at.count(1), default=1, help="publish every k-th state (1 = 1 kHz)"
    )
    p.add_argument(
        "--planner-timeout",
        type=at.positive(),
        default=0.1,
        help="planner heartbeat timeout before a controlled stand [s]",
    )
    p.add_argument(
        "--duration",
        type=at.positive(),
        default=None,
        help="stop after this much device time [s] (with --autostart: of walking; "
        "default: until a signal)",
    )
    p.add_argument(
        "--autostart",
        action="store_true",
        help="send start as soon as the planner is alive (scripted runs)",
    )
    p.add_argument("--step-length", type=at.nonnegative, default=None, help="step length [m]")
    p.add_argument(
        "--report",
        default=None,
        metavar="FILE",
        help="write a JSON report (counters, final state) at exit",
    )
    p.add_argument(
        "--fake",
        action="store_true",
        help="trivial stand-in backend instead of the physics (bridge tests/bench)",
    )
    p.add_argument(
        "--round-trips",
        action="store_true",
        help="record state-to-plan round trips into the report (benchmark)",
    )
    p.add_argument(
        "--codec",
        choices=("msgpack", "json"),
        default="msgpack",
        help="wire codec (json: naive baseline for the benchmark)",
    )
    p.add_argument(
        "--slow-exit",
        action="store_true",
        help="return normally after shutdown instead of ending the process at once",
    )
    add_session_arguments(p, listens=True)


def _backend(args: argparse.Namespace):
    if args.fake:
        from bridge.testing import FakeExoskeleton

        return FakeExoskeleton()
    from bridge.sim_adapter import make_sim_backend

    return make_sim_backend(profile=args.profile, step_length=args.step_length, plant=args.plant)


def _autostart(node, stop: threading.Event) -> None:
    needs_planner = node.config.require_planner
    while not stop.is_set() and needs_planner and not node.planner.state(time.monotonic()).alive:
        stop.wait(0.01)
    if not stop.is_set():
        node.submit_command("start")


def _report(path: str, node, wall_s: float) -> None:
    import numpy as np

    from bridge.cli_support import write_report

    st = node.state
    out = {
        "device_id": node.config.device_id,
        "boot": node.boot,
        "wall_s": wall_s,
        "t": node.t_now,
        "mode": st.mode if st else "idle",
        "step_index": st.step_index if st else 0,
        "seq": st.seq if st else 0,
        "faults": node.faults,
        "rung": node.rung,
        "counters": node.counters.snapshot(),
        "modes_seen": sorted(node.modes_seen),
        "planner_hb_max_gap_s": node.planner.max_gap,
        "tick_max_s": node.stats.tick_max,
        "tick_overruns": node.stats.tick_overruns,
        "rungs": list(node.rungs),
        "planner_lost_age_s": node.lost_age,
        "slow_state_puts": node.stats.slow_puts.as_dict(),
        "plan_seq": {boot: w.report().as_dict() for boot, w in node.plan_seq.items()},
    }
    metrics = getattr(node.backend, "metrics", None)
    if metrics is not None:
        out["metrics"] = metrics().as_dict()
    rt = np.asarray(node.stats.round_trips_ms)
    if rt.size:
        out["round_trip_ms"] = {
            "median": float(np.median(rt)),
            "p99": float(np.percentile(rt, 99)),
            "n": int(rt.size),
            "samples": rt.tolist(),
        }
    if node.stats.record:
        out["tick_ms"] = list(node.stats.tick_ms)
        out["put_ms"] = list(node.stats.put_ms)
    write_report(path, out)


def run(args: argparse.Namespace) -> int:
    from bridge.cli_support import (
        finish_node_process,
        freeze_heap,
        session_config,
        start_node_process,
    )
    from bridge.exo_node import ExoNode, ExoNodeConfig
    from bridge.session import open_session

    stop = start_node_process()
    backend = _backend(args)
    freeze_heap()  # no full collections stalling the 1 kHz loop and its heartbeat
    cfg = ExoNodeConfig(
        device_id=args.device_id,
        require_planner=not args.standalone,
        state_decimation=args.decimation,
        speed=args.speed,
        planner_timeout=args.planner_timeout,
        record_round_trips=args.round_trips,
        codec=args.codec,
    )
    t0 = time.monotonic()
    with open_session(session_config(args, "device")) as session:
        node = ExoNode(session, backend, cfg)
        try:
            if args.autostart:
                threading.Thread(target=_autostart, args=(node, stop), daemon=True).start()
            print(f"ddpc sim: device {args.device_id} up (boot {node.boot})", file=sys.stderr)
            node.run(stop, duration=args.duration, from_walking=args.autostart)
        finally:
            stop.set()
            node.close()
            if args.report:
                _report(args.report, node, time.monotonic() - t0)
    return finish_node_process(args.slow_exit)
