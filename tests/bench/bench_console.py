"""The console's costs: Rerun logging per state (batched in its own thread vs one ``log`` call
per state), what the caller pays to hand a batch over, the live metrics, the 3D view update,
and reading a session back for replay.

The point of the recorder is that the thread receiving states only does a queue put: the
1 kHz loop never waits on Rerun. The naive row logs each state with ``rec.log`` as a
per-tick logger would.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from console.backend import PlannerStatus
from console.metrics import MetricsAccumulator
from console.recorder import Recorder, RecorderConfig
from console.replay import recompute_metrics
from core.types import ExoState, PlanSegment
from tests.bench.common import print_table, summarize, time_calls

BATCH = 40
"""States per batch: the console drains at 25 Hz a 1 kHz stream [-]."""


def _states(n: int, t0: float = 0.0) -> list[ExoState]:
    rng = np.random.default_rng(0)
    return [
        ExoState(t=t0 + k * 1e-3, seq=k, eta=rng.normal(size=6), mu=rng.normal(size=4),
                 com=rng.normal(size=3), q=rng.normal(size=12), mode="walking")
        for k in range(n)
    ]  # fmt: skip


def _plan(t: float) -> PlanSegment:
    return PlanSegment(t, 0.02, np.zeros((20, 6)), np.zeros((20, 4)), source="ddpc", stamp=t)


def bench_recorder(tmp: Path, repeats: int) -> list:
    rows = []
    status = PlannerStatus("ddpc", 1.0, 2.0, 1, 0, 0)
    rec = Recorder(RecorderConfig(tmp / "bench.rrd", "bench"))
    batches = [_states(BATCH, t0=i * BATCH * 1e-3) for i in range(repeats + 3)]
    it = iter(batches)
    submit = time_calls(lambda: rec.submit(next(it), [_plan(0.0)], status), repeats)
    rows.append(summarize("recorder.submit (caller side)", "queue put", f"{BATCH} states",
                          submit))  # fmt: skip
    t0 = time.perf_counter()
    rec.wait_idle()
    rec.close()
    drained = (time.perf_counter() - t0) * 1e3
    # Thread side: time the same batch logging synchronously (what the thread does per batch).
    rec2 = Recorder(RecorderConfig(tmp / "bench2.rrd", "bench2"))
    it2 = iter([_states(BATCH, t0=i * BATCH * 1e-3) for i in range(repeats + 3)])
    log_batch = time_calls(lambda: rec2._log_batch(_Batch(next(it2), [_plan(0.0)], status)),
                           repeats)  # fmt: skip
    rec2.close()
    rows.append(summarize("recorder batch (its thread)", "send_columns", f"{BATCH} states",
                          log_batch))  # fmt: skip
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

    rows.append(summarize("rr.log per state (4 streams)", "naive", f"{BATCH} states",
                          time_calls(per_state, max(repeats // 4, 5))))  # fmt: skip
    naive.disconnect()
    return rows, drained


class _Batch:  # the recorder's private batch shape, for timing its thread's work alone
    def __init__(self, states, plans, status):
        self.states, self.plans, self.status = states, plans, status


def bench_metrics(repeats: int) -> list:
    n = 1000
    rng = np.random.default_rng(1)
    cols = (
        np.arange(n) * 1e-3,
        rng.normal(size=(n, 6)),
        rng.normal(size=(n, 6)),
        rng.normal(size=n),
        np.full(n, 2),
        np.zeros(n, dtype=int),
        np.zeros(n, dtype=int),
    )
    acc = MetricsAccumulator()
    return [summarize("metrics.add_batch", "numpy", f"{n} samples",
                      time_calls(lambda: acc.add_batch(*cols), repeats))]  # fmt: skip


def bench_replay(tmp: Path) -> list:
    rec = Recorder(RecorderConfig(tmp / "replay.rrd", "replay"))
    for i in range(250):  # 10 s at 1 kHz
        rec.submit(_states(BATCH, t0=i * BATCH * 1e-3), [], None)
    rec.close()
    samples = time_calls(lambda: recompute_metrics(tmp / "replay.rrd"), 5, warmup=1)
    return [summarize("recompute_metrics (.rrd)", "RrdReader", "10 s at 1 kHz", samples)]


def bench_view(repeats: int) -> list:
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
    repeats = 20 if quick else 200
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rec_rows, drained = bench_recorder(tmp, repeats)
        rows = rec_rows + bench_metrics(repeats) + bench_replay(tmp) + bench_view(repeats)
    per_state_naive = rows[2].median_ms / BATCH * 1e3
    per_state_batch = rows[1].median_ms / BATCH * 1e3
    extra = {
        "per state, batched in the recorder thread [us]": f"{per_state_batch:.1f}",
        "per state, naive rr.log x4 [us]": f"{per_state_naive:.1f}",
        "caller's cost per state [us]": f"{rows[0].median_ms / BATCH * 1e3:.2f}",
        "recorder drain after the burst [ms]": f"{drained:.1f}",
    }
    if not quiet:
        print_table("console: Rerun logging, metrics, replay, 3D view", rows, extra)
    return {"rows": [r.as_dict() for r in rows], **extra}


if __name__ == "__main__":
    main()
