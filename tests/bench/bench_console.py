"""The console's costs: Rerun logging, the recording's size per hour, replay time and memory
per hour, the whole stack's CPU at rest and walking (per process), and the 3D view update.

Each figure is set against the naive or previous way in the same run:

1. logging a batch of 40 states: the caller's queue put, the recorder thread (lean reduction,
   live metrics, columns sent every few seconds), and ``rr.log`` per state (naive);
2. the recording of a synthetic walking session (:mod:`tests.bench.synthetic`, 1 kHz
   states) as the lean recording and as every state logged per batch (format 1, the
   console before the lean recording), in MB per hour of walking;
3. reading each back for its metrics: wall time and peak RSS of a fresh process, per hour
   of recording;
4. ``ddpc console`` with its page open in chromium (3D canvas hidden, scene updates still
   received; ``$EXO_DDPC_BENCH_CANVAS=1`` draws it), 60 s at rest then 60 s walking: CPU
   seconds per wall second of each process of its tree (:mod:`tests.bench.stack_load`) and
   of the page's chromium, the sim's real-time factor, RSS.

``--quick``: fewer repetitions, a 1-minute session, 15 s windows.
``$EXO_DDPC_BENCH_STACK_ONLY=1``: only part 4 (the stack's CPU).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from console.backend import PlannerStatus
from console.recorder import Recorder, RecorderConfig
from core.types import ExoState, PlanSegment
from tests.bench import synthetic
from tests.bench.bench_replay import load
from tests.bench.common import Timing, print_table, summarize, time_calls

BATCH = 40
"""States per batch: the console drains at 25 Hz a 1 kHz stream [-]."""
ROOT = Path(__file__).resolve().parents[2]


def _states(n: int, t0: float = 0.0) -> list[ExoState]:
    rng = np.random.default_rng(0)
    return [
        ExoState(t=t0 + k * 1e-3, seq=k, eta=rng.normal(size=6), mu=rng.normal(size=4),
                 com=rng.normal(size=3), q=rng.normal(size=12), mode="walking")
        for k in range(n)
    ]  # fmt: skip


def _plan(t: float) -> PlanSegment:
    return PlanSegment(t, 0.02, np.zeros((20, 6)), np.zeros((20, 4)), source="ddpc", stamp=t)


def bench_logging(tmp: Path, repeats: int) -> list[Timing]:
    status = PlannerStatus("ddpc", 1.0, 2.0, 1, 0, 0)
    rec = Recorder(RecorderConfig(tmp / "bench.rrd", "bench"))
    batches = iter([_states(BATCH, t0=i * BATCH * 1e-3) for i in range(repeats + 3)])
    submit = time_calls(lambda: rec.submit(next(batches), [_plan(0.0)], status), repeats)
    rec.wait_idle()
    rec.close()
    # the recorder thread's work per batch, amortized: a long run of batches, timed whole
    rec2 = Recorder(RecorderConfig(tmp / "bench2.rrd", "bench2"))
    n = max(repeats, 250)
    many = [_states(BATCH, t0=i * BATCH * 1e-3) for i in range(n)]
    t0 = time.process_time()
    for i, b in enumerate(many):
        rec2.submit(b, [_plan(i * BATCH * 1e-3)], status)
    rec2.wait_idle()
    per_batch = (time.process_time() - t0) * 1e3 / n
    rec2.close()
    naive = rr.RecordingStream("bench-naive", recording_id="naive")
    naive.set_sinks(rr.FileSink(str(tmp / "naive.rrd")))
    states = _states(BATCH)

    def per_state() -> None:
        for s in states:
            naive.set_time("sim_time", duration=s.t)
            naive.log("com/left", rr.Scalars(s.eta[:3]))
            naive.log("com/right", rr.Scalars(s.eta[3:]))
            naive.log("cop/left", rr.Scalars(s.mu[:2]))
            naive.log("cop/right", rr.Scalars(s.mu[2:]))

    naive_ms = time_calls(per_state, max(repeats // 4, 5))
    naive.disconnect()
    return [
        summarize("recorder.submit (caller side)", "queue put", f"{BATCH} states", submit),
        Timing("recorder thread, per batch", "lean rows, CPU", f"{BATCH} states (avg of {n})",
               per_batch, per_batch, n),
        summarize("rr.log per state (4 streams)", "naive", f"{BATCH} states", naive_ms),
    ]


def _v1_record(path: Path, seconds: float) -> None:
    """Every state logged per batch, the way the console recorded before the lean format."""
    rec = rr.RecordingStream("exo-ddpc", recording_id=path.stem)
    rec.set_sinks(rr.FileSink(str(path)))
    codes = {"idle": 0, "standing": 1, "walking": 2, "stopping": 3, "estop": 4, "fallen": 5}
    for states, _plans, _ in synthetic.batches(seconds):
        ns = np.array([round(s.t * 1e9) for s in states], dtype=np.int64)
        idx = [rr.TimeColumn("sim_time", duration=ns.astype("timedelta64[ns]"))]
        eta, mu = np.array([s.eta for s in states]), np.array([s.mu for s in states])
        for k, v in (
            ("com/left", eta[:, :3]), ("com/right", eta[:, 3:]), ("cop/left", mu[:, :2]),
            ("cop/right", mu[:, 2:]), ("reference/com/left", eta[:, :3]),
            ("reference/com/right", eta[:, 3:]), ("state/com_world", [s.com for s in states]),
            ("state/mode", [float(codes[s.mode]) for s in states]),
            ("state/faults", [float(s.faults) for s in states]),
            ("state/step_index", [float(s.step_index) for s in states]),
            ("state/stance", [float(s.stance) for s in states]),
            ("state/q", [s.q for s in states]),
        ):  # fmt: skip
            rec.send_columns(k, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(v)))
    rec.flush()
    rec.disconnect()


_READ = (
    "import resource, sys, time; from console.replay import summarize; t0 = time.perf_counter();"
    " m = summarize(sys.argv[1]).metrics; print(time.perf_counter() - t0, m.rows,"
    " resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
)


def read_cost(path: Path) -> tuple[float, int, float]:
    """(wall s, rows, peak RSS MB) of summarizing ``path`` in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _READ, str(path)], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout.split()  # fmt: skip
    return float(out[0]), int(out[1]), float(out[2])


def bench_recording(tmp: Path, minutes: float) -> tuple[list[Timing], dict[str, str]]:
    secs = minutes * 60.0
    lean, old = tmp / "lean.rrd", tmp / "every-state.rrd"
    synthetic.record(Recorder(RecorderConfig(lean, "lean")), secs)
    _v1_record(old, secs)
    per_h = 60.0 / minutes
    rows, extra = [], {}
    for name, path in (("lean (format 2)", lean), ("every state (format 1)", old)):
        wall, n, rss = read_cost(path)
        mb = path.stat().st_size / 1e6
        rows.append(Timing(f"summary from .rrd, {minutes:g} min", name, f"{n} rows, {mb:.1f} MB",
                           wall * 1e3, wall * 1e3, 1))  # fmt: skip
        extra[f"{name}: MB per hour of walking"] = f"{mb * per_h:.1f}"
        extra[f"{name}: replay s per hour / peak RSS MB"] = (
            f"{wall * per_h:.2f} / {rss:.0f} ({load()})")
    return rows, extra


def bench_stack(window_s: float) -> dict[str, str]:
    """The whole console stack with the page open: CPU per process at rest and walking."""
    from tests.bench.stack_load import ConsoleRun, lighten, measure
    from tests.browser.harness import CHROMIUM, browser_page

    if not Path(CHROMIUM).exists():
        return {"stack": f"skipped: {CHROMIUM} is missing"}
    out: dict[str, str] = {}
    canvas = os.environ.get("EXO_DDPC_BENCH_CANVAS") == "1"
    with tempfile.TemporaryDirectory() as d, ConsoleRun(Path(d), port=18970,
                                                        start_s=600.0) as run, \
            browser_page(run.url, 1100, 760, timeout_s=300) as page:  # fmt: skip
        page.get_by_role("button", name="E-STOP").wait_for()
        if not canvas:
            lighten(page)
        time.sleep(15.0)  # warm-up
        for name in ("rest", "walking"):
            if name == "walking":
                page.get_by_role("button", name="Start walking").click()
                time.sleep(10.0)
            w = measure(run, page, name, window_s)
            cores = ", ".join(f"{k} {v:.3f}" for k, v in w.cores.items())
            out[f"{name}: cores over {w.wall_s:.0f} s"] = f"{cores} ({load()} at its end)"
            out[f"{name}: the page's chromium, cores"] = (
                f"{w.browser_cores:.3f} (3D canvas {'drawn' if canvas else 'hidden'})")
            rtf = "?" if w.rtf is None else f"{w.rtf:.2f}"
            out[f"{name}: sim real-time factor / RSS MB"] = (
                f"{rtf} / " + ", ".join(f"{k} {v:.0f}" for k, v in w.rss_mb.items()))
            out[f"{name}: recording MB per hour"] = f"{w.rrd_mb_per_h:.1f}"
    return out


def bench_view(repeats: int) -> list[Timing]:
    import viser

    from console.fake_walker import toy_mjcf
    from console.view3d import DeviceView

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "toy.xml"
        path.write_text(toy_mjcf())
        server = viser.ViserServer(host="127.0.0.1", port=18790, verbose=False)
        try:
            view = DeviceView(server, str(path))
            st = _states(1)[0]
            st.base = np.array([0, 0, 0.9, 1, 0, 0, 0.0])
            samples = time_calls(lambda: view.update(st, _plan(0.0)), repeats)
        finally:
            server.stop()
    return [summarize("DeviceView.update", "mj_kinematics", "7 geoms + markers", samples)]


def main(quick: bool = False, quiet: bool = False) -> dict:
    if os.environ.get("EXO_DDPC_BENCH_STACK_ONLY") == "1":  # only the stack's CPU (part 4)
        extra = bench_stack(15.0 if quick else 60.0)
        if not quiet:
            print_table("console: the stack's CPU with the page open", [], extra)
        return extra
    repeats = 20 if quick else 200
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows = bench_logging(tmp, repeats)
        rec_rows, extra = bench_recording(tmp, 1.0 if quick else 5.0)
        rows += rec_rows + bench_view(repeats)
    extra = {
        "per state, recorder thread [us]": f"{rows[1].median_ms / BATCH * 1e3:.1f}",
        "per state, naive rr.log x4 [us]": f"{rows[2].median_ms / BATCH * 1e3:.1f}",
        "caller's cost per state [us]": f"{rows[0].median_ms / BATCH * 1e3:.2f}",
        **extra,
        **bench_stack(15.0 if quick else 60.0),
    }
    if not quiet:
        print_table("console: logging, recording size, replay, stack CPU, 3D view", rows, extra)
    return {"rows": [r.as_dict() for r in rows], **extra}


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
