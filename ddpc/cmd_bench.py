"""``ddpc bench``: run the benchmarks in ``tests/bench`` and print their tables."""

from __future__ import annotations

import argparse
import json
import runpy
import sys
from pathlib import Path

HELP = "run the benchmarks (tests/bench/bench_*.py) and print median/p99 tables"

BENCH_DIR = Path(__file__).resolve().parents[1] / "tests" / "bench"
LONG = frozenset({"soak"})
"""Benchmarks that run for an hour by default: only when named, never in a plain ``ddpc bench``."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "names",
        nargs="*",
        help="benchmark names (e.g. core, sim); default: all but the long soak (name it: soak)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object with all results")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")


def discover() -> dict[str, Path]:
    """Benchmark name -> script path."""
    return {p.stem.removeprefix("bench_"): p for p in sorted(BENCH_DIR.glob("bench_*.py"))}


def run(args: argparse.Namespace) -> int:
    found = discover()
    if args.list:
        print("\n".join(f"{n} (long: only when named)" if n in LONG else n for n in found))
        return 0
    unknown = [n for n in args.names if n not in found]
    if unknown:
        print(f"unknown benchmark(s) {unknown}; available: {sorted(found)}", file=sys.stderr)
        return 2
    root = str(BENCH_DIR.parents[1])
    if root not in sys.path:
        sys.path.insert(0, root)  # benchmarks import tests.bench.common
    results: dict[str, object] = {}
    for name in args.names or [n for n in found if n not in LONG]:
        module = runpy.run_path(str(found[name]), run_name="ddpc_bench")
        results[name] = module["main"](quick=args.quick, quiet=args.json)
    if args.json:
        print(json.dumps(results, default=float))
    return 0
