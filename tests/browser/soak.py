"""A standing-and-walking soak of the console on the real stack with the page open.

``python -m tests.browser.soak --minutes 30``: starts the simulated exoskeleton, the planner
and the console (its defaults: planner timeout 0.5 s) with chromium showing the page, then
alternates standing and walking (nominal, pressed on the page) and watches the device's
states for any fault it latches by itself (none is expected: the script never presses
E-STOP). A latched fault is logged with the device's status (planner heartbeat gap, tick
time) and reset from the page, and the soak goes on. Prints what it saw and the CPU of each
process (sampled every 10 s), and writes it as JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from console.app import ConsoleApp, ConsoleConfig
from console.latency import freeze_heap
from console.recorder import Recorder, RecorderConfig
from console.session import ConsoleSession, fault_names
from tests.browser.flow import open_tab
from tests.browser.harness import browser_page, wait_for


def _procs(be) -> dict[str, psutil.Process]:
    me = psutil.Process()
    out = {"console": me, "sim": psutil.Process(be.sim.proc.pid),
           "planner": psutil.Process(be.planner.proc.pid)}  # fmt: skip
    for i, q in enumerate(p for p in me.children(recursive=True) if "chrom" in p.name()):
        out[f"chromium/{i}"] = q
    for i, q in enumerate(psutil.Process(be.planner.proc.pid).children(recursive=True)):
        out[f"planner-worker/{i}"] = q
    return out


def _cpu(procs: dict[str, psutil.Process]) -> dict[str, float]:
    got: dict[str, float] = {}
    for name, q in procs.items():
        try:
            cpu = q.cpu_percent(None)
        except psutil.Error:
            continue
        key = name.split("/")[0]
        got[key] = got.get(key, 0.0) + cpu
    return got


def soak(data: Path, minutes: float, phase_s: float) -> dict:
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=data))
    rec = Recorder(RecorderConfig(data / "soak.rrd", "soak"))
    app = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18720))
    freeze_heap()
    faults: list[dict] = []
    cpu: list[dict[str, float]] = []
    gaps: list[float] = []
    rtf: list[float] = []
    try:
        with browser_page(app.url, 1280, 820, timeout_s=300) as page:
            page.get_by_role("button", name="E-STOP").wait_for()
            open_tab(page, "Walk")
            procs = _procs(be)
            _cpu(procs)
            end = time.monotonic() + 60.0 * minutes
            walking, switch_at, cpu_at = False, time.monotonic() + phase_s, time.monotonic()
            t_dev, t_wall = be.latest_state().t, time.monotonic()
            while time.monotonic() < end:
                time.sleep(0.05)
                st = be.latest_state()
                now = time.monotonic()
                if st.faults:
                    dev = be.client.status("device")
                    info = dict(dev.info) if dev is not None else {}
                    faults.append({"wall_s": round(now - (end - 60 * minutes), 1), "t": st.t,
                                   "faults": fault_names(st.faults), "mode": st.mode,
                                   "device": info})  # fmt: skip
                    print("fault latched by itself:", faults[-1], flush=True)
                    wait_for(lambda: be.latest_state().mode != "walking", "a stand", 120.0)
                    page.get_by_role("button", name="Reset faults").click()
                    wait_for(lambda: not be.latest_state().faults, "the reset", 60.0)
                    walking = False
                if now >= switch_at:
                    name = "Stop walking" if walking else "Start walking"
                    page.get_by_role("button", name=name).click()
                    walking, switch_at = not walking, now + phase_s
                if now - cpu_at >= 10.0:
                    cpu.append(_cpu(procs))
                    rtf.append((st.t - t_dev) / (now - t_wall))
                    t_dev, t_wall, cpu_at = st.t, now, now
                    dev = be.client.status("device")
                    if dev is not None:
                        gaps.append(float(dev.info.get("planner_hb_max_gap_ms", "nan")))
    finally:
        app.close()
        be.close()
        live = rec.close()
    keys = sorted({k for c in cpu for k in c})
    return {
        "minutes": minutes,
        "refresh_errors": app.errors,
        "faults_latched_by_themselves": len(faults),
        "faults": faults,
        "steps": live.steps,
        "walking_s": live.walking_s,
        "falls": live.falls,
        "planner_hb_max_gap_ms": max(gaps) if gaps else None,
        "real_time_factor_median": float(np.median(rtf)) if rtf else None,
        "cpu_percent_median": {k: float(np.median([c.get(k, 0.0) for c in cpu])) for k in keys},
        "cpu_percent_p90": {
            k: float(np.percentile([c.get(k, 0.0) for c in cpu], 90)) for k in keys
        },
        "load_average": os.getloadavg(),
    }


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--phase", type=float, default=60.0, help="standing / walking phase [s]")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        report = soak(Path(d), args.minutes, args.phase)
    text = json.dumps(report, indent=2, default=float)
    print(text)
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
