"""``ddpc planner``: the planner node (nominal, LIP-MPC or DDPC) on Zenoh."""

from __future__ import annotations

import argparse
import sys
import time

HELP = "run a planner (nominal, lip, ddpc, ...) as a Zenoh node driving one device"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from bridge.cli_support import add_session_arguments
    from core import planners
    from ddpc import argtypes as at

    p.add_argument("--device-id", default="exo1", help="device id to plan for")
    p.add_argument(
        "--controller",
        choices=planners.names(),
        default="ddpc",
        help="which planner to run",
    )
    p.add_argument(
        "--model",
        default=None,
        metavar="G_FILE",
        help="data-driven model snapshot for ddpc (from 'ddpc fit')",
    )
    p.add_argument(
        "--online",
        action="store_true",
        help="ddpc: learn G online (5 s nominal, then T=250 rebuilt every 1.5 s)",
    )
    p.add_argument("--profile", default=None, help="user profile of the nominal gait")
    p.add_argument("--step-length", type=at.positive(), default=None, help="step length [m]")
    p.add_argument(
        "--delay",
        type=at.nonnegative,
        default=0.0,
        help="fault injection: delay added to every plan [s]",
    )
    p.add_argument(
        "--drop", type=at.fraction, default=0.0, help="fault injection: fraction of plans not sent"
    )
    p.add_argument("--seed", type=at.count(0), default=0, help="seed of the drop draw")
    p.add_argument(
        "--codec",
        choices=("msgpack", "json"),
        default="msgpack",
        help="wire codec of plans (json: naive baseline for the benchmark)",
    )
    p.add_argument(
        "--fake", action="store_true", help="trivial stand-in planner (bridge tests/bench)"
    )
    p.add_argument(
        "--report", default=None, metavar="FILE", help="write a JSON report (counters) at exit"
    )
    p.add_argument(
        "--slow-exit",
        action="store_true",
        help="return normally after shutdown instead of ending the process at once",
    )
    add_session_arguments(p, listens=False)


def _planner(args: argparse.Namespace):
    if args.fake:
        from bridge.testing import FakePlanner

        return FakePlanner(source=args.controller)
    from bridge.planner_adapter import make_planner

    return make_planner(
        args.controller,
        model=args.model,
        profile=args.profile,
        step_length=args.step_length,
        online=args.online,
    )


def run(args: argparse.Namespace) -> int:
    from bridge.cli_support import (
        finish_node_process,
        freeze_heap,
        session_config,
        start_node_process,
        write_report,
    )
    from bridge.planner_node import PlannerNode, PlannerNodeConfig
    from bridge.session import open_session

    stop = start_node_process()
    cfg = PlannerNodeConfig(
        device_id=args.device_id, delay=args.delay, drop=args.drop, seed=args.seed, codec=args.codec
    )
    planner = _planner(args)
    freeze_heap()  # no full collections stalling the heartbeat thread
    with open_session(session_config(args, "planner")) as session:
        node = PlannerNode(session, planner, cfg)
        node.start()
        print(
            f"ddpc planner: {args.controller} for {args.device_id} up (boot {node.boot})",
            file=sys.stderr,
        )
        try:
            while not stop.wait(0.05):
                pass
        finally:
            node.stop()
            close = getattr(planner, "close", None)
            if close is not None:
                close()
            if args.report:
                out = {
                    "boot": node.boot,
                    "counters": node.counters.snapshot(),
                    "max_solve_ms": node.max_solve_ms,
                    "state_seq": node.state_seq.report().as_dict(),
                    "time": time.time(),
                }
                write_report(args.report, out)
    return finish_node_process(args.slow_exit)
