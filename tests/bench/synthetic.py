"""A synthetic session at 1 kHz for recording-size and replay benchmarks (no simulator).

The toy walker of the fake backend (analytic CoM, feet and joint angles) walks 0.12 m steps
of 1 s with a small seeded noise on every measured value (a real device's sensors never
repeat a value); a 20-point plan arrives every 10 ms and the batches come at 25 Hz, 40 states
each, as the console's poll loop drains them. Only the public ``Recorder.submit`` is used, so
the same script records with any version of the recorder (``python -m tests.bench.synthetic
OUT.rrd MINUTES`` under another checkout gives its "before" file).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from console.backend import PlannerStatus
from console.fake_walker import ToyWalker
from core.types import ExoState, PlanSegment

BATCH = 40
"""States per submitted batch [-]."""
NOISE = 2e-4
"""Standard deviation of the measurement noise [m, rad]."""


def _plan(st: ExoState, rng: np.random.Generator) -> PlanSegment:
    eta = st.eta[None, :] + 1e-3 * np.arange(20)[:, None] + rng.normal(0, 1e-4, (20, 6))
    return PlanSegment(st.t, 0.02, eta, np.tile(st.mu, (20, 1)), source="ddpc", stamp=st.t)


def _walk(seconds: float, walk_from: float, seed: int) -> list[tuple[list, list]]:
    """(states, plans) per batch of a session that stands ``walk_from`` s, then walks."""
    rng = np.random.default_rng(seed)
    w = ToyWalker()
    w.cmd.step_length = 0.12
    out: list[tuple[list, list]] = []
    states: list[ExoState] = []
    plans: list[PlanSegment] = []
    for k in range(round(seconds * 1000)):
        if k == round(walk_from * 1000):
            w.cmd.walking = True
        w.advance(1e-3)
        s = w.state
        st = replace(s, eta=s.eta + rng.normal(0, NOISE, 6), mu=s.mu + rng.normal(0, NOISE, 4),
                     q=s.q + rng.normal(0, NOISE, 12), com=s.com.copy(), cop=s.cop.copy(),
                     foot_l=s.foot_l.copy(), foot_r=s.foot_r.copy())  # fmt: skip
        states.append(st)
        if k % 10 == 0:
            plans.append(_plan(st, rng))
        if len(states) == BATCH:
            out.append((states, plans))
            states, plans = [], []
    return out


def _shifted(batch: tuple[list, list], dt: float, dx: float, dstep: int) -> tuple[list, list]:
    """A batch moved ``dt`` [s] later, ``dx`` [m] further and ``dstep`` steps on."""
    states, plans = batch
    off = np.array([dx, 0.0, 0.0])
    moved = [replace(s, t=s.t + dt, seq=s.seq + round(dt * 1000), step_index=s.step_index + dstep,
                     com=s.com + off, foot_l=s.foot_l + off, foot_r=s.foot_r + off,
                     cop=s.cop + off[:2]) for s in states]  # fmt: skip
    return moved, [replace(p, t0=p.t0 + dt, stamp=p.stamp + dt) for p in plans]


def batches(seconds: float, walk_from: float = 5.0, seed: int = 0, loop_s: float = 60.0):
    """(states, plans, status) batches: a stand of ``walk_from`` s, then walking; sessions
    longer than ``walk_from + loop_s`` repeat the first ``loop_s`` s of walking (moved on in
    time, distance and steps), which keeps an hour's benchmark file quick to make."""
    status = PlannerStatus("ddpc", 1.0, 2.0, 0, 0, 0, "G001")
    first = _walk(min(seconds, walk_from + loop_s), walk_from, seed)
    for b in first:
        yield (*b, status)
    n_stand = round(walk_from * 1000) // BATCH
    loop = first[n_stand:]
    if not loop:
        return
    span = len(loop) * BATCH * 1e-3
    dx = loop[-1][0][-1].foot_l[0] - loop[0][0][0].foot_l[0] + 0.12  # about one more step
    dstep = loop[-1][0][-1].step_index - loop[0][0][0].step_index + 1
    done, k = len(first) * BATCH * 1e-3, 1
    while done < seconds - 1e-9:
        for b in loop:
            if done >= seconds - 1e-9:
                return
            yield (*_shifted(b, k * span, k * dx, k * dstep), status)
            done += BATCH * 1e-3
        k += 1


def record(recorder, seconds: float, walk_from: float = 5.0) -> float:
    """Submits a synthetic session to ``recorder`` (closed after); returns the wall time [s]."""
    t0 = time.perf_counter()
    for states, plans, status in batches(seconds, walk_from):
        recorder.submit(states, plans, status)
        backlog = getattr(recorder, "backlog", None)  # older recorders: a queue of batches
        if (backlog() if backlog else recorder._queue.qsize() * BATCH) > 8000:
            recorder.wait_idle()  # keep the backlog (and memory) bounded
    recorder.close()
    return time.perf_counter() - t0


def main() -> None:
    from console.recorder import Recorder, RecorderConfig

    out, minutes = Path(sys.argv[1]), float(sys.argv[2])
    wall = record(Recorder(RecorderConfig(out, out.stem)), minutes * 60.0)
    print(f"{out}: {minutes:g} min synthetic session, {out.stat().st_size / 1e6:.1f} MB, "
          f"recorded in {wall:.1f} s")


if __name__ == "__main__":
    main()
