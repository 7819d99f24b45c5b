"""State-to-plan round trip across two processes on loopback.

``ddpc sim --fake`` streams state at 1 kHz (paced to the wall clock) and ``ddpc planner --fake``
answers every 10 ms slot with a 20-point plan stamped with the state time; the device measures
the wall time from publishing the state to receiving the plan stamped with it. The stand-in
planner computes nothing, so the figures are the bridge's (encode, Zenoh, decode, thread hops).
Loss: state sequence gaps seen by the planner, plan sequence gaps seen by the device, and plans
the device never matched to a state. Compared side by side with a naive stdlib-JSON codec.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bridge.session import free_port
from tests.bench.common import print_table, summarize

ROOT = Path(__file__).resolve().parents[2]
WARMUP = 50
"""Round trips dropped at the start (connection set-up) [-]."""


def run_pair(codec: str, duration: float, tmp: Path) -> dict:
    """Runs device + planner processes for ``duration`` [s]; returns the device/planner reports."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    common = ["--port", str(port), "--codec", codec, "--fake", "--device-id", f"bench{port}"]
    py = [sys.executable, "-m", "ddpc"]
    rep_d, rep_p = tmp / f"dev-{codec}.json", tmp / f"pl-{codec}.json"
    dev = subprocess.Popen(
        [
            *py,
            "sim",
            *common,
            "--duration",
            str(duration),
            "--autostart",
            "--round-trips",
            "--report",
            str(rep_d),
        ],
        env=env,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    pl = subprocess.Popen(
        [*py, "planner", *common, "--report", str(rep_p)],
        env=env,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    try:
        dev.wait(timeout=duration + 30)
    finally:
        pl.send_signal(signal.SIGINT)
        pl.wait(timeout=10)
        if dev.poll() is None:
            dev.kill()
    return {"device": json.loads(rep_d.read_text()), "planner": json.loads(rep_p.read_text())}


def main(quick: bool = False, quiet: bool = False) -> dict:
    duration = 3.0 if quick else 10.0
    rows, out = [], {}
    with tempfile.TemporaryDirectory() as d:
        for codec in ("msgpack", "json"):
            rep = run_pair(codec, duration, Path(d))
            dc, pc = rep["device"]["counters"], rep["planner"]["counters"]
            rt = np.asarray(rep["device"]["round_trip_ms"]["samples"])[WARMUP:]
            impl = "msgspec msgpack" if codec == "msgpack" else "naive stdlib json"
            rows.append(
                summarize(
                    "state->plan round trip, 2 procs",
                    impl,
                    "state 1 kHz ~700 B, plan 100 Hz N=20",
                    rt,
                )
            )
            out[codec] = {
                "median_ms": float(np.median(rt)),
                "p99_ms": float(np.percentile(rt, 99)),
                "max_ms": float(rt.max()),
                "n": int(rt.size),
                "state_sent": dc.get("state_tx", 0),
                "state_received": pc.get("state_rx", 0),
                "state_gaps": pc.get("state_gap", 0),
                "plan_sent": pc.get("plan_tx", 0),
                "plan_received": dc.get("plan_rx", 0),
                "plan_gaps": dc.get("plan_seq_gap", 0),
                "replans_skipped": pc.get("replan_skipped", 0),
                "lag_resyncs": dc.get("lag_resync", 0),
            }
    if not quiet:
        notes = {}
        for codec, r in out.items():
            notes[codec] = (
                f"states {r['state_received']}/{r['state_sent']} received, {r['state_gaps']} "
                f"seq gaps; plans {r['plan_received']}/{r['plan_sent']} received, "
                f"{r['plan_gaps']} seq gaps, {r['replans_skipped']} 10 ms slots skipped; "
                f"max {r['max_ms']:.2f} ms"
            )
        notes["target"] = "p99 <= 3 ms, no loss on loopback"
        print_table(
            f"bridge round trip ({duration:g} s per codec, first {WARMUP} dropped)", rows, notes
        )
    return out


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
