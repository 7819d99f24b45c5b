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
from tests.bench.common import print_table, summarize, time_calls

ROOT = Path(__file__).resolve().parents[2]
WARMUP = 50
"""Round trips dropped at the start (connection set-up) [-]."""


def run_pair(codec: str, duration: float, tmp: Path, fake: bool = True) -> dict:
    """Runs device + planner processes for ``duration`` [s] of walking; returns the reports.

    ``fake``: stand-in device and planner (the bridge alone); else the MuJoCo simulation and
    the nominal planner (the bridge inside a busy 1 kHz physics process).
    """
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    common = ["--port", str(port), "--codec", codec, "--device-id", f"bench{port}"]
    dev_extra = ["--fake"] if fake else ["--planner-timeout", "0.5"]
    pl_extra = ["--fake"] if fake else ["--controller", "nominal"]
    py = [sys.executable, "-m", "ddpc"]
    rep_d, rep_p = tmp / f"dev-{codec}-{fake}.json", tmp / f"pl-{codec}-{fake}.json"
    pl = subprocess.Popen(
        [*py, "planner", *common, *pl_extra, "--report", str(rep_p)],
        env=env,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    dev = subprocess.Popen(
        [
            *py,
            "sim",
            *common,
            *dev_extra,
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
    try:
        dev.wait(timeout=duration + 90)
    finally:
        pl.send_signal(signal.SIGINT)
        pl.wait(timeout=10)
        if dev.poll() is None:
            dev.kill()
    return {"device": json.loads(rep_d.read_text()), "planner": json.loads(rep_p.read_text())}


def _figures(rep: dict) -> tuple[np.ndarray, dict]:
    dc, pc = rep["device"]["counters"], rep["planner"]["counters"]
    rt = np.asarray(rep["device"]["round_trip_ms"]["samples"])[WARMUP:]
    return rt, {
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


CASES = (
    ("msgpack", True, "msgspec msgpack"),
    ("json", True, "naive stdlib json"),
    ("msgpack", False, "msgpack, MuJoCo device"),
)
"""(codec, stand-in nodes, label); the physics case runs only without --quick."""


def codec_rows(repeats: int) -> list:
    """Encode + validated decode of one state and one N=20 plan, per codec."""
    from bridge.codec import JsonCodec, MsgpackCodec
    from core.types import ExoState, PlanSegment

    rng = np.random.default_rng(0)
    st = ExoState(t=1.0, seq=1000, eta=rng.normal(size=6), q=rng.normal(size=12))
    seg = PlanSegment(
        t0=1.0, dt=0.02, eta=rng.normal(size=(20, 6)), mu=rng.normal(size=(20, 4)), source="ddpc"
    )
    rows = []
    for codec, label in ((MsgpackCodec(), "msgspec msgpack"), (JsonCodec(), "naive stdlib json")):

        def state_rt(c=codec):
            c.decode_state(c.encode_state(st, "d"), "d")

        def plan_rt(c=codec):
            c.decode_plan(c.encode_plan(seg, "d", "b", 0.0), "d")

        n_state = len(codec.encode_state(st, "d"))
        n_plan = len(codec.encode_plan(seg, "d", "b", 0.0))
        rows.append(
            summarize("state encode+decode", label, f"{n_state} B", time_calls(state_rt, repeats))
        )
        rows.append(
            summarize("plan N=20 encode+decode", label, f"{n_plan} B", time_calls(plan_rt, repeats))
        )
    return rows


def main(quick: bool = False, quiet: bool = False) -> dict:
    duration = 3.0 if quick else 10.0
    crows = codec_rows(200 if quick else 2000)
    if not quiet:
        print_table("bridge codec (one process)", crows)
    rows, out = [], {"codec": [r.as_dict() for r in crows]}
    with tempfile.TemporaryDirectory() as d:
        for codec, fake, label in CASES:
            if quick and not fake:
                continue
            rt, fig = _figures(run_pair(codec, duration, Path(d), fake))
            size = "state 1 kHz ~700 B, plan 100 Hz N=20" if fake else "state 1 kHz, nominal"
            rows.append(summarize("state->plan round trip, 2 procs", label, size, rt))
            out[label] = fig
    if not quiet:
        notes = {}
        for label, r in out.items():
            if label == "codec":
                continue
            notes[label] = (
                f"state seq gaps {r['state_gaps']} of {r['state_received']} received; plan "
                f"seq gaps {r['plan_gaps']} of {r['plan_received']}; {r['replans_skipped']} "
                f"10 ms slots skipped; max {r['max_ms']:.2f} ms; {r['lag_resyncs']} pacing "
                "resyncs"
            )
        notes["target"] = "p99 <= 3 ms, no loss on loopback"
        print_table(
            f"bridge round trip ({duration:g} s walking per case, first {WARMUP} dropped)",
            rows,
            notes,
        )
    return out


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
