"""Memory soak: ``ddpc console`` walking with its page open, RSS of every process sampled.

The console (its page in chromium, 3D canvas hidden) walks the nominal gait for
``$EXO_DDPC_SOAK_MIN`` minutes (default 60; ``--quick``: 5) after a 2-minute warm-up; every
30 s the RSS of each process of its tree is sampled. The table gives, per process, the RSS at
the start and the end and the growth per hour (least-squares slope over the samples), and
the sim's real-time factor (the growth of a stack running behind real time is per wall hour,
not per hour of walking: both are printed). Target: the tree grows <= 50 MB per hour.

``$EXO_DDPC_SOAK_PHASES=WALK_S,STAND_S`` alternates walking and standing (pressed on the
page; default: walking only). Every 2 s the page's status line is read: every fault latched
(the soak never presses E-STOP, so none is expected) is listed with its names and wall time,
reset from the page, and the walk goes on. ``$EXO_DDPC_SOAK_KEEP=DIR`` keeps the console's
data folder (its session recording: a real recording of the soak's length) in ``DIR``.

A long soak runs only when named (``ddpc bench soak``), never as part of ``ddpc bench``.
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from tests.bench.bench_replay import load
from tests.bench.stack_load import ConsoleRun, device_time, lighten, sample_tree
from tests.browser.harness import browser_page

SAMPLE_S = 30.0
"""Seconds between RSS samples [s]."""
POLL_S = 2.0
"""Seconds between reads of the page's status (faults, mode) [s]."""
WARMUP_S = 120.0
"""Walking before the first sample [s]."""
_FAULTS = re.compile(r"faults \(latched\)\**\s+([^\n|]+)")
_MODE = re.compile(r"mode\**\s+(\w+)\s*\|\s*\**stance")


START_GRACE_S = 30.0
"""Wall time a Start may take to show as walking before the soak presses it again [s] (a
loaded machine runs the device at a fraction of real time)."""


def _click(page, name: str) -> float:
    """Presses the button; returns when (time.monotonic) [s]."""
    page.get_by_role("button", name=name).click()
    return time.monotonic()


def _status(page) -> tuple[str, str]:
    """(mode, latched faults as the page names them: "none" when none)."""
    text = page.locator("body").inner_text(timeout=60_000)
    m, f = _MODE.search(text), _FAULTS.search(text)
    return (m.group(1) if m else "?"), (f.group(1).strip() if f else "?")


def _recover(page, mode: str, timeout_s: float = 180.0) -> None:
    """Stops a walking device, waits until it stands (or lies), and resets its faults."""
    if mode in ("walking", "stopping"):
        _click(page, "Stop walking")
    deadline, faults = time.monotonic() + timeout_s, "?"
    while mode in ("walking", "stopping", "?") and time.monotonic() < deadline:
        time.sleep(1.0)
        mode, _ = _status(page)
    _click(page, "Reset faults")
    while time.monotonic() < deadline:
        time.sleep(1.0)
        mode, faults = _status(page)
        if faults == "none" and mode in ("standing", "idle"):
            return
    print(f"soak: no stand without faults after {timeout_s:g} s ({mode}, {faults})", flush=True)


def _phases() -> tuple[float, float] | None:
    raw = os.environ.get("EXO_DDPC_SOAK_PHASES", "").strip()
    if not raw:
        return None
    walk, stand = (float(x) for x in raw.split(","))
    return walk, stand


def soak(minutes: float, port: int = 18975) -> dict[str, str]:
    """Runs the soak and returns its figures (as printed)."""
    keep = os.environ.get("EXO_DDPC_SOAK_KEEP")
    phases = _phases()
    folder = nullcontext(keep) if keep else tempfile.TemporaryDirectory()
    latched: list[str] = []
    with folder as d, ConsoleRun(Path(d), port=port, start_s=900.0) as run, \
            browser_page(run.url, 1100, 760, timeout_s=300) as page:  # fmt: skip
        assert run.proc is not None
        page.get_by_role("button", name="E-STOP").wait_for()
        lighten(page)
        started = t_start = _click(page, "Start walking")
        time.sleep(WARMUP_S)
        samples, restarts, loads, stands = [], 0, [], 0
        d0, t_end = device_time(page), time.monotonic() + minutes * 60.0
        walking, switch_at, sample_at = True, time.monotonic() + (phases or (1e18,))[0], 0.0
        while True:
            now = time.monotonic()
            if now >= sample_at:
                samples.append(sample_tree(run.proc.pid))
                loads.append(os.getloadavg()[0])
                sample_at = now + SAMPLE_S
                rss = ", ".join(f"{k} {v:.0f}" for k, v in sorted(samples[-1].rss_mb.items()))
                print(f"soak: sample {len(samples)} at {now - t_start:.0f} s: RSS MB {rss}; "
                      f"load {loads[-1]:.1f}", flush=True)  # a crash keeps what was seen
            if now >= t_end:
                break
            time.sleep(POLL_S)
            mode, faults = _status(page)
            if len(samples) == 1:
                print(f"soak: the page reads mode {mode}, faults {faults}", flush=True)
            if faults not in ("none", "?"):
                dev = device_time(page)
                latched.append(f"{faults} at {time.monotonic() - t_start:.0f} s wall, device t "
                               f"{dev if dev is None else round(dev, 1)} s ({mode})")  # fmt: skip
                print(f"soak: latched by itself: {latched[-1]}", flush=True)
                _recover(page, mode)  # as the page says: stop, wait for the stand, reset
                restarts += 1
                if walking:
                    started = _click(page, "Start walking")
                continue
            late = time.monotonic() - started > START_GRACE_S
            if walking and late and mode not in ("walking", "?"):
                restarts += 1  # stopped without a fault: walk on
                started = _click(page, "Start walking")
            if phases and time.monotonic() >= switch_at:
                walking = not walking
                started = _click(page, "Start walking" if walking else "Stop walking")
                stands += 0 if walking else 1
                switch_at = time.monotonic() + phases[0 if walking else 1]
        d1 = device_time(page)
        log = run.stop()
    t = np.array([s.t for s in samples]) - samples[0].t
    wall_h = t[-1] / 3600.0
    rtf = (d1 - d0) / t[-1] if d0 is not None and d1 is not None and t[-1] > 0 else None
    what = (f"walking {phases[0]:g} s / standing {phases[1]:g} s, {stands} stands"
            if phases else "walking")  # fmt: skip
    out = {"soak": f"{t[-1] / 60:.1f} min ({what}) after {WARMUP_S / 60:.0f} min warm-up, "
                   f"{len(samples)} samples, {restarts} walk restarts"}  # fmt: skip
    out["faults latched by themselves"] = f"{len(latched)}: {'; '.join(latched) or '-'}"
    roles = sorted({k for s in samples for k in s.rss_mb})
    total = np.array([sum(s.rss_mb.values()) for s in samples])
    for role in [*roles, "tree"]:
        y = total if role == "tree" else np.array([s.rss_mb.get(role, np.nan) for s in samples])
        slope = np.polyfit(t / 3600.0, y, 1)[0] if len(t) > 2 else float("nan")
        per_walk = f", {slope / rtf:.1f} MB per hour of device time" if rtf else ""
        out[f"{role}: RSS MB start -> end, growth"] = (
            f"{y[0]:.0f} -> {y[-1]:.0f}, {slope:+.1f} MB per wall hour{per_walk}")
    out["sim real-time factor"] = "?" if rtf is None else f"{rtf:.2f}"
    out["wall hours sampled"] = f"{wall_h:.2f}"
    out["machine"] = (f"1-min load avg over the samples: median {np.median(loads):.2f}, max "
                      f"{max(loads):.2f}; {load()} at the end")  # fmt: skip
    if keep and run.rrd is not None and run.rrd.exists():
        out["recording"] = f"{run.rrd} ({run.rrd.stat().st_size / 1e6:.1f} MB)"
    tail = [ln for ln in log.splitlines() if "fault" in ln.lower() or "lost" in ln.lower()]
    last = f", last: {tail[-1]}" if tail else ""
    out["console log lines naming faults"] = f"{len(tail)}{last}"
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
