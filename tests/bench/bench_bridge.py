"""State-to-plan round trip across two processes on loopback, and where messages are lost.

``ddpc sim --fake`` streams state at 1 kHz (paced to the wall clock) and ``ddpc planner --fake``
answers every 10 ms slot with a 20-point plan stamped with the state time; the device measures
the wall time from publishing the state to receiving the plan stamped with it. The stand-in
planner computes nothing, so the figures are the bridge's (encode, Zenoh, decode, thread hops).

Loss is counted at each stage: states the device published (``state_tx``), states the planner
received, sequence numbers between the first and last received that never arrived (missing;
reordered and duplicated ones are counted apart), and how many of the missing ones the device
had published with a slow put (one that waited on a full transmit queue: Zenoh's DROP
publisher waits ``wait_before_drop``, then discards). The same for plans at the device. The
device's tick work time (commands, plans, backend, publish) and its overruns of the 1 ms period
show what the publishing costs the control loop.

Cases: the bridge as configured (mutual TLS with the role access policy, data transmit queue
of 16 batches) with msgpack, the same over plain TCP without authentication (``--auth none``:
what TLS and access control cost), and with a naive stdlib-JSON codec; the MuJoCo device;
both nodes squeezed onto one CPU next to a busy loop with Zenoh's default queue (2 batches)
and with the bridge's (the stall that loses samples, reproduced on purpose); and the planner
frozen (SIGSTOP) for a few seconds, a subscriber that stops reading, to show that the device
loop does not stall on it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge.session import free_port
from tests.bench.common import print_table, summarize, time_calls

ROOT = Path(__file__).resolve().parents[2]
WARMUP = 50
"""Round trips dropped at the start (connection set-up) [-]."""
BURST = 20
"""A missing state within this many numbers after a slow put counts as lost in the burst that
put started (the first put waits ``wait_before_drop`` and drops, the next ones drop at once
while the queue stays full) [-]."""


@dataclass(frozen=True)
class Case:
    """One two-process run."""

    label: str
    """Row label."""
    codec: str = "msgpack"
    """Wire codec of both nodes."""
    fake: bool = True
    """Stand-in device and planner (the bridge alone); False: MuJoCo device, nominal planner."""
    tx_queue: int | None = None
    """Data transmit queue of both nodes [batches]; None: the bridge's default."""
    starve: bool = False
    """Pin both nodes and a busy loop to one CPU (a starved transmit thread) [-]."""
    freeze: float = 0.0
    """SIGSTOP the planner this long in the middle of the run [s]; 0: never."""
    full_only: bool = False
    """Skipped with --quick."""
    auth: str = "tls"
    """``--auth`` of both nodes: "tls" (the default, mutual TLS + access policy) or "none"."""


CASES = (
    Case("msgpack, mutual TLS"),
    Case("msgpack, plain TCP", auth="none"),
    Case("naive stdlib json", codec="json"),
    Case("msgpack, MuJoCo device", fake=False, full_only=True),
    Case("1 CPU+busy, queue 2", tx_queue=2, starve=True, full_only=True),
    Case("1 CPU+busy, queue 16", starve=True, full_only=True),
    Case("planner frozen 6 s", freeze=6.0, full_only=True),
)


def _pin(cpu: int):
    return lambda: os.sched_setaffinity(0, {cpu})


def run_pair(case: Case, duration: float, tmp: Path) -> dict:
    """Runs device + planner processes for ``duration`` [s] of walking; returns the reports."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    common = ["--port", str(port), "--codec", case.codec, "--device-id", f"bench{port}"]
    common += ["--tls-dir", str(tmp / "tls")] if case.auth == "tls" else ["--auth", "none"]
    if case.tx_queue is not None:
        common += ["--tx-queue", str(case.tx_queue)]
    dev_extra = ["--fake"] if case.fake else []
    dev_extra += ["--planner-timeout", "0.5"]
    pl_extra = ["--fake"] if case.fake else ["--controller", "nominal"]
    py = [sys.executable, "-m", "ddpc"]
    rep_d, rep_p = tmp / f"dev-{port}.json", tmp / f"pl-{port}.json"
    pin = _pin(min(os.sched_getaffinity(0))) if case.starve else None
    hog = None
    if case.starve:
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"], preexec_fn=pin)
    kw = {"env": env, "stderr": subprocess.DEVNULL, "cwd": ROOT, "preexec_fn": pin}
    pl = subprocess.Popen([*py, "planner", *common, *pl_extra, "--report", str(rep_p)], **kw)
    dev_cmd = [*py, "sim", *common, *dev_extra, "--duration", str(duration), "--autostart"]
    dev = subprocess.Popen([*dev_cmd, "--round-trips", "--report", str(rep_d)], **kw)
    try:
        if case.freeze:
            _freeze_midway(pl, dev, duration, case.freeze)
        dev.wait(timeout=duration + 90)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
        pl.send_signal(signal.SIGCONT)
        pl.send_signal(signal.SIGINT)
        pl.wait(timeout=10)
        if dev.poll() is None:
            dev.kill()
    return {"device": json.loads(rep_d.read_text()), "planner": json.loads(rep_p.read_text())}


def _freeze_midway(pl, dev, duration: float, freeze: float) -> None:
    """Stops the planner process for ``freeze`` [s] about a second into the walk, so that it
    reads again for a few seconds before the device ends (``freeze`` < ``duration`` - 3 s).

    Loopback TCP buffers absorb about 4 s of the state stream; past that the device's
    transmit queue fills and states are dropped (true congestion). The freeze stays under
    Zenoh's 10 s lease, so the link survives."""
    time.sleep(3.0)  # start-up (imports, session, arming) is 1.5-2.5 s
    if dev.poll() is None:
        pl.send_signal(signal.SIGSTOP)
        time.sleep(freeze)
        pl.send_signal(signal.SIGCONT)


def _figures(rep: dict) -> tuple[np.ndarray, dict]:
    dv, pr = rep["device"], rep["planner"]
    dc, pc = dv["counters"], pr["counters"]
    rt = np.asarray(dv["round_trip_ms"]["samples"])[WARMUP:]
    tick, put = np.asarray(dv["tick_ms"]), np.asarray(dv["put_ms"])
    ss, puts = pr["state_seq"], dv["slow_state_puts"]
    plans = list(dv["plan_seq"].values())
    return rt, {
        "median_ms": float(np.median(rt)),
        "p99_ms": float(np.percentile(rt, 99)),
        "max_ms": float(rt.max()),
        "n": int(rt.size),
        "state_sent": dc.get("state_tx", 0),
        "state_received": ss["received"],
        "state_missing": ss["missing"],
        "state_late": ss["late"],
        "state_duplicates": ss["duplicates"],
        "state_tail_missing": max(dv["seq"] - ss["last"], 0),
        "state_missing_after_slow_put": _after_slow(ss["missing_seqs"], puts["seqs"]),
        "slow_puts": puts["count"],
        "put_max_ms": puts["max_ms"],
        "plan_sent": pc.get("plan_tx", 0),
        "plan_received": sum(p["received"] for p in plans),
        "plan_missing": sum(p["missing"] for p in plans),
        "tick_median_ms": float(np.median(tick)),
        "tick_p99_ms": float(np.percentile(tick, 99)),
        "tick_max_ms": float(tick.max()),
        "tick_overruns": dv["tick_overruns"],
        "ticks": int(tick.size),
        "tick_ms": tick,
        "put_ms": put,
        "put_p99_ms": float(np.percentile(put, 99)),
        "replans_skipped": pc.get("replan_skipped", 0),
        "lag_resyncs": dc.get("lag_resync", 0),
        "planner_lost": dc.get("planner_lost", 0),
        "planner_hb_max_gap_ms": dv["planner_hb_max_gap_s"] * 1e3,
    }


def _after_slow(missing: list[int], slow: list[int]) -> int:
    """How many missing numbers lie within :data:`BURST` after a slow put."""
    s = np.asarray(sorted(slow))
    if not s.size:
        return 0
    m = np.asarray(missing)
    i = np.searchsorted(s, m, side="right") - 1  # the last slow put at or before each
    return int(np.sum((i >= 0) & (m - s[np.maximum(i, 0)] < BURST)))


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


def echo_rows(tls_dir: Path, repeats: int, rounds: int) -> list:
    """Put -> subscriber -> put back between two sessions of one process (700 B), with mutual
    TLS and the access policy and over plain TCP, alternated ``rounds`` times: the transport's
    own cost, without the two processes' scheduling."""
    import threading

    from bridge.credentials import CertificateFolder
    from bridge.session import connector, listener, open_session

    folder = CertificateFolder(tls_dir)
    samples: dict[str, list[np.ndarray]] = {"mutual TLS": [], "plain TCP": []}
    payload = b"x" * 700
    for _ in range(rounds):
        for label, tls in (("mutual TLS", True), ("plain TCP", False)):
            port = free_port()
            a = open_session(listener(port, folder.identity("device") if tls else None))
            b = open_session(connector(port, folder.identity("planner") if tls else None), 10.0)
            back = threading.Event()
            b.declare_subscriber("exo/echo/state", lambda smp, b=b: b.put(
                "exo/echo/plan", smp.payload.to_bytes()))  # fmt: skip
            a.declare_subscriber("exo/echo/plan", lambda smp, ev=back: ev.set())
            pub = a.declare_publisher("exo/echo/state", express=True)
            time.sleep(1.0)  # the subscriptions reach the other session
            rt = []
            for i in range(repeats + WARMUP):
                back.clear()
                t0 = time.perf_counter()
                pub.put(payload)
                if back.wait(1.0) and i >= WARMUP:
                    rt.append((time.perf_counter() - t0) * 1e3)
            a.close()
            b.close()
            samples[label].append(np.asarray(rt))
    return [summarize("echo 700 B, 2 sessions 1 proc", label, "", np.concatenate(x))
            for label, x in samples.items()]


def loss_note(r: dict) -> str:
    """One line of stage-by-stage loss and device-loop cost."""
    return (
        f"state {r['state_sent']} sent, {r['state_received']} received, "
        f"{r['state_missing']} missing ({r['state_missing_after_slow_put']} within {BURST} "
        f"after a slow put; {r['state_tail_missing']} at the end), {r['state_late']} late, "
        f"{r['state_duplicates']} dup; plans {r['plan_sent']} sent, {r['plan_missing']} missing"
        f"\n      device: tick max {r['tick_max_ms']:.2f} ms, {r['tick_overruns']} of {r['ticks']} "
        f"over 1 ms; {r['slow_puts']} state puts >= 0.5 ms (max {r['put_max_ms']:.2f} ms); "
        f"round trip max {r['max_ms']:.2f} ms; {r['lag_resyncs']} pacing resyncs; planner "
        f"heartbeat max gap {r['planner_hb_max_gap_ms']:.0f} ms, lost {r['planner_lost']}x"
    )


def seqwatch_rows() -> tuple[list, dict[str, str]]:
    """Two numbered messages ``gap`` apart (the issue's memory attack, scaled down so that the
    naive set of holes fits): time and memory of main's naive accounting against ours."""
    import tracemalloc

    from bridge.seqwatch import SeqWatch
    from tests.test_bridge_fuzz import NaiveSeqWatch

    impls = (("naive set of holes", NaiveSeqWatch), ("counted, 4096-bit window", SeqWatch))
    rows, notes = [], {}
    for gap in (10**4, 10**6):
        for label, make in impls:
            w = make()
            w.see(1)
            t0 = time.perf_counter()
            w.see(1 + gap)
            ms = (time.perf_counter() - t0) * 1e3
            rows.append(summarize("2 msgs, seq gap", label, f"gap {gap:.0e}", np.array([ms])))
            w = make()
            tracemalloc.start()
            w.see(1)
            w.see(1 + gap)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            notes[f"{label}, gap {gap:.0e}"] = f"{peak / 1e6:.3f} MB allocated"
    notes["the issue's gap 3e9"] = "naive: ~210 GB (never finishes); counted: as above"
    return rows, notes


def _latency_line(case: str, impl: str, ms: list[float]) -> str:
    if not ms:
        return f"{case:<34} {impl:<28} {'-':>9} {'-':>9} {'-':>9} {0:>5}"
    a = np.asarray(ms)
    return (f"{case:<34} {impl:<28} {np.median(a):>9.1f} {np.percentile(a, 99):>9.1f} "
            f"{a.max():>9.1f} {a.size:>5}")  # fmt: skip


def _rss_line(node: str, impl: str, res) -> str:
    mem = [m for _, m in res.rss.get(node, []) if np.isfinite(m)]
    if not mem:
        return f"{node:<10} {impl:<28} (no samples)"
    return (f"{node:<10} {impl:<28} {mem[0]:>9.1f} {max(mem):>9.1f} {mem[-1]:>9.1f} "
            f"{res.late_growth_mb(node):>+12.1f} {len(mem):>6}")  # fmt: skip


def flood_figures(quick: bool, quiet: bool) -> dict:
    """The fuzz-and-flood soak (tests/bench/soak.py: MuJoCo device + planner processes, mutual
    TLS, a flooder holding the planner's and operator's certificates, and once the device's
    too) with and without the flood in one run:
    node memory (RSS start/peak/end) and e-stop latencies (target: latched within 100 ms)."""
    from tests.bench.soak import report, run_soak

    dur = 20.0 if quick else 60.0
    out, results = {}, []
    load = [" ".join(Path("/proc/loadavg").read_text().split()[:3])]
    cases = (("no flood", False, ""), ("flood", True, "planner,operator"),
             ("flood + device key", True, "planner,operator,device"))  # fmt: skip
    for label, flood, roles in cases:
        with tempfile.TemporaryDirectory(prefix="soak-") as d:
            res = run_soak(dur, flood=flood, tmp=Path(d), roles=roles or "planner,operator")
        load.append(" ".join(Path("/proc/loadavg").read_text().split()[:3]))
        rate = res.flood.get("rate_per_s", 0.0)
        impl = f"{label} ({rate:.0f}/s)" if flood else label
        results.append((impl, res))
        out[label] = {"report": report(res), "ack_ms": res.ack_ms, "latch_ms": res.latch_ms,
                      "rss": res.rss, "unacked": res.unacked, "cycles": res.cycles,
                      "flood": res.flood, "notes": res.notes}  # fmt: skip
    out["load_average"] = load
    if quiet:
        return out
    print(f"\n## e-stop latency, fuzz-and-flood soak ({dur:g} s each, MuJoCo device walking)")
    head = f"{'case':<34} {'impl':<28} {'median ms':>9} {'p99 ms':>9} {'max ms':>9} {'n':>5}"
    print(head + "\n" + "-" * len(head))
    for impl, res in results:
        print(_latency_line("e-stop: send -> ESTOP in state", impl, res.latch_ms))
        print(_latency_line("e-stop: send -> acknowledged", impl, res.ack_ms))
    for impl, res in results:
        print(f"  {impl}: {res.cycles} e-stop cycles, {res.unacked} unacked; "
              f"{res.walked_steps} steps walked before the e-stops")  # fmt: skip
    print("  target: every e-stop latched within 100 ms")
    print("\n## node memory (RSS [MB], sampled every 0.5 s from the flood's start)")
    head = (f"{'node':<10} {'impl':<28} {'start':>9} {'peak':>9} {'end':>9} "
            f"{'2nd half':>12} {'n':>6}")  # fmt: skip
    print(head + "\n" + "-" * len(head))
    for node in ("device", "planner"):
        for impl, res in results:
            print(_rss_line(node, impl, res))
    print("  flood: as the planner and operator roles (the default); + device key: also forged")
    print("  states (the console's view of the state stream is then the attacker's)")
    print(f"  load average (1/5/15 min) before and after each: {' | '.join(load)}")
    for label, *_ in cases[1:]:
        print(f"\n### {label}\n" + out[label]["report"])
    return out


def main(quick: bool = False, quiet: bool = False) -> dict:
    duration = 3.0 if quick else 10.0
    crows = codec_rows(200 if quick else 2000)
    if not quiet:
        print_table("bridge codec (one process)", crows)
    srows, snotes = seqwatch_rows()
    if not quiet:
        print_table("sequence accounting under two forged numbers", srows, snotes)
    rows, loop_rows, out = [], [], {"codec": [r.as_dict() for r in crows]}
    with tempfile.TemporaryDirectory() as d:
        from bridge.credentials import ROLES, CertificateFolder

        for role in ROLES:  # made once, before the node pairs start
            CertificateFolder(Path(d) / "tls").identity(role)
        erows = echo_rows(Path(d) / "tls", 300 if quick else 2000, 1 if quick else 3)
        out["echo"] = [r.as_dict() for r in erows]
        if not quiet:
            print_table("transport echo (one process; TLS+access control vs plain)", erows)
        for case in CASES:
            if quick and case.full_only:
                continue
            rt, fig = _figures(run_pair(case, duration, Path(d)))
            size = "state 1 kHz ~700 B, plan 100 Hz N=20" if case.fake else "state 1 kHz, nominal"
            if not case.freeze:  # a frozen planner answers seconds late: no round trip
                rows.append(summarize("state->plan round trip, 2 procs", case.label, size, rt))
            loop_rows.append(summarize("device tick work", case.label, "", fig.pop("tick_ms")))
            loop_rows.append(summarize("device state put", case.label, "", fig.pop("put_ms")))
            out[case.label] = fig
    if not quiet:
        notes = {k: loss_note(r) for k, r in out.items() if k not in ("codec", "echo")}
        notes["load average"] = " ".join(Path("/proc/loadavg").read_text().split()[:3])
        notes["target"] = "p99 <= 3 ms, no loss on loopback (the unstressed cases)"
        print_table(
            f"bridge round trip ({duration:g} s walking per case, first {WARMUP} dropped)",
            rows,
            notes,
        )
        print_table("device loop, 1 kHz (work per tick; one state publish)", loop_rows)
    out["flood"] = flood_figures(quick, quiet)
    return out


if __name__ == "__main__":
    if "--flood-only" in sys.argv:  # the soak tables alone (about 4 min)
        flood_figures(quick="--quick" in sys.argv, quiet=False)
    else:
        main(quick="--quick" in sys.argv)
