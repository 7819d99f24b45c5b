"""Memory soak: ``ddpc console`` walking with its page open, RSS of every process sampled.

The console (its page in chromium, 3D canvas hidden) walks the nominal gait for
``$EXO_DDPC_SOAK_MIN`` minutes (default 60; ``--quick``: 5) after a 2-minute warm-up; every
30 s the RSS of each process of its tree is sampled. The table gives, per process, the RSS at
the start and the end and the growth per hour (least-squares slope over the samples), and
the sim's real-time factor (the growth of a stack running behind real time is per wall hour,
not per hour of walking: both are printed). Target: the tree grows <= 50 MB per hour.

The walk is restarted if it stops (a fall latches a fault: the soak resets and walks on, and
counts it).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from tests.bench.bench_replay import load
from tests.bench.stack_load import ConsoleRun, device_time, lighten, sample_tree
from tests.browser.harness import browser_page

SAMPLE_S = 30.0
"""Seconds between RSS samples [s]."""
WARMUP_S = 120.0
"""Walking before the first sample [s]."""


def _walk(page) -> None:
    page.get_by_role("button", name="Start walking").click()


def soak(minutes: float, port: int = 18975) -> dict[str, str]:
    """Runs the soak and returns its figures (as printed)."""
    with tempfile.TemporaryDirectory() as d, ConsoleRun(Path(d), port=port) as run, \
            browser_page(run.url, 1100, 760, timeout_s=300) as page:  # fmt: skip
        assert run.proc is not None
        page.get_by_role("button", name="E-STOP").wait_for()
        lighten(page)
        _walk(page)
        time.sleep(WARMUP_S)
        samples, restarts, loads = [], 0, []
        d0, t_end = device_time(page), time.monotonic() + minutes * 60.0
        while True:
            samples.append(sample_tree(run.proc.pid))
            loads.append(os.getloadavg()[0])
            if time.monotonic() >= t_end:
                break
            time.sleep(SAMPLE_S)
            text = page.locator("body").inner_text(timeout=60_000)
            if "mode** walking" not in text and "mode walking" not in text:
                restarts += 1  # stopped (a fall?): reset and walk on
                page.get_by_role("button", name="Reset faults").click()
                time.sleep(2.0)
                _walk(page)
        d1 = device_time(page)
    t = np.array([s.t for s in samples]) - samples[0].t
    wall_h = t[-1] / 3600.0
    rtf = (d1 - d0) / t[-1] if d0 is not None and d1 is not None and t[-1] > 0 else None
    out = {"soak": f"{t[-1] / 60:.1f} min walking after {WARMUP_S / 60:.0f} min warm-up, "
                   f"{len(samples)} samples, {restarts} walk restarts"}  # fmt: skip
    roles = sorted({k for s in samples for k in s.rss_mb})
    total = np.array([sum(s.rss_mb.values()) for s in samples])
    for role in [*roles, "tree"]:
        y = total if role == "tree" else np.array([s.rss_mb.get(role, np.nan) for s in samples])
        slope = np.polyfit(t / 3600.0, y, 1)[0] if len(t) > 2 else float("nan")
        per_walk = f", {slope / rtf:.1f} MB per hour of walking" if rtf else ""
        out[f"{role}: RSS MB start -> end, growth"] = (
            f"{y[0]:.0f} -> {y[-1]:.0f}, {slope:+.1f} MB per wall hour{per_walk}")
    out["sim real-time factor"] = "?" if rtf is None else f"{rtf:.2f}"
    out["wall hours sampled"] = f"{wall_h:.2f}"
    out["machine"] = (f"1-min load avg over the samples: median {np.median(loads):.2f}, max "
                      f"{max(loads):.2f}; {load()} at the end")  # fmt: skip
    return out


def main(quick: bool = False, quiet: bool = False) -> dict:
    minutes = 5.0 if quick else float(os.environ.get("EXO_DDPC_SOAK_MIN", "60"))
    figures = soak(minutes)
    if not quiet:
        print("\n## console memory soak (RSS of the process tree)")
        for k, v in figures.items():
            print(f"  {k}: {v}")
    return figures


if __name__ == "__main__":
    import sys

    main(quick="--quick" in sys.argv)
