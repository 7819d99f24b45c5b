"""Shared helpers for the benchmarks: timing loops and the printed tables.

Each ``bench_<name>.py`` defines ``main(quick=False, quiet=False) -> dict`` that prints its
tables (unless quiet) and returns the figures; ``ddpc bench`` runs them all.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Timing:
    """Summary of repeated timings of one case."""

    case: str
    """What was timed."""
    impl: str
    """Implementation (ours, naive, reference...)."""
    size: str
    """Problem size in words (e.g. "T=400 Tini=10 N=20, G 120x340")."""
    median_ms: float
    """Median time per call [ms]."""
    p99_ms: float
    """99th percentile time per call [ms]."""
    n: int
    """Number of timed calls."""

    def as_dict(self) -> dict:
        return asdict(self)


def time_calls(
    fn: Callable[[], object], repeats: int, warmup: int = 3, setup: Callable[[], None] | None = None
) -> np.ndarray:
    """Times ``repeats`` calls of ``fn`` [ms]; ``setup`` runs untimed before each call."""
    for _ in range(warmup):
        if setup is not None:
            setup()
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - t0) * 1e3
    return out


def summarize(case: str, impl: str, size: str, samples_ms: np.ndarray) -> Timing:
    """Median and p99 of timing samples [ms]."""
    return Timing(
        case=case,
        impl=impl,
        size=size,
        median_ms=float(np.median(samples_ms)),
        p99_ms=float(np.percentile(samples_ms, 99)),
        n=len(samples_ms),
    )


def load_average() -> str:
    """The machine's load average (1, 5, 15 min), to read a shared machine's timings by."""
    import os

    return "{:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def print_table(title: str, rows: list[Timing], extra: dict[str, str] | None = None) -> None:
    """Prints a fixed-width table of timings, with optional notes below it."""
    print(f"\n## {title}")
    head = f"{'case':<34} {'impl':<22} {'median ms':>10} {'p99 ms':>10} {'n':>6}  size"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r.case:<34} {r.impl:<22} {r.median_ms:>10.3f} {r.p99_ms:>10.3f} {r.n:>6}  {r.size}"
        )
    for key, value in (extra or {}).items():
        print(f"  {key}: {value}")
