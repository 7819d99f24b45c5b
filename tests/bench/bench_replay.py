"""Replay of a session recording of known length: wall time and peak memory per hour.

A synthetic walking session (:mod:`tests.bench.synthetic`: 1 kHz states of the toy walker,
0.12 m steps of 1 s, seeded sensor noise) is recorded by the console's recorder as the lean
format, ``$EXO_DDPC_REPLAY_MIN`` minutes long (default 60; ``--quick``: 5). While it is made,
the distance walked is computed naively from every 1 kHz state (the path length of the
midpoint of the soles while walking), independently of the metrics code. Then a fresh process
summarizes the file (``console.replay.summarize``, what ``ddpc summary`` and
``ddpc replay --metrics`` run) and reports its wall time and peak RSS.

Beside it, the way before (format 1: every state, one small chunk per stream and batch) is
recorded for a shorter stretch (1/6 of the length, at least 1 min) and read back both by this
checkout and, when ``$EXO_DDPC_BEFORE`` names a checkout of the old code (e.g. /work/main
before this change), by that checkout's ``recompute_metrics``; every figure is scaled to an
hour of session. The load average is printed beside the figures (a shared machine slows the
wall times, not the memory).

``$EXO_DDPC_REPLAY_OLD=0`` leaves out the format 1 file (its reading takes minutes per minute).
``$EXO_DDPC_REPLAY_FILE=A.rrd``: instead, a real recording (e.g. the one a ``ddpc bench soak``
keeps) is read back the same way, its figures scaled by its own length (device time).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from console.recorder import Recorder, RecorderConfig
from tests.bench import synthetic

ROOT = Path(__file__).resolve().parents[2]
LIMIT_MB = 500.0
"""Peak memory allowed to a replay of any file (issue 16) [MB]."""

_READ_NEW = (
    "import resource, sys, time; from console.replay import summarize; t0 = time.perf_counter();"
    " m = summarize(sys.argv[1]).metrics; print(time.perf_counter() - t0, m.rows, m.steps,"
    " m.distance_m, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
)
_READ_OLD = (
    "import resource, sys, time; from console.replay import recompute_metrics;"
    " t0 = time.perf_counter(); m = recompute_metrics(sys.argv[1]); print(time.perf_counter()"
    " - t0, getattr(m, 'rows', -1), m.steps, getattr(m, 'distance_m', float('nan')),"
    " resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
)


def load() -> str:
    """The machine's load average (1, 5, 15 min) in words."""
    a, b, c = os.getloadavg()
    return f"load avg {a:.2f} / {b:.2f} / {c:.2f} on {os.cpu_count()} cores"


def make_lean(path: Path, seconds: float) -> dict[str, float]:
    """Records a synthetic session; returns its known figures, computed from every state."""
    rec = Recorder(RecorderConfig(path, path.stem))
    dist, steps0, steps1, prev = 0.0, None, 0, None
    t0 = time.perf_counter()
    for states, plans, status in synthetic.batches(seconds):
        for s in states:
            mid = 0.5 * (s.foot_l[:2] + s.foot_r[:2])
            if prev is not None and s.mode in ("walking", "stopping"):
                dist += float(np.hypot(*(mid - prev)))
            prev = mid
        steps0 = states[0].step_index if steps0 is None else steps0
        steps1 = states[-1].step_index
        rec.submit(states, plans, status)
        if rec.backlog() > 8000:
            rec.wait_idle()  # the generator outruns the recorder thread: bound the backlog
    rec.close()
    return {"distance_m": dist, "steps": float(steps1 - (steps0 or 0)),
            "record_s": time.perf_counter() - t0}  # fmt: skip


def read(path: Path, root: Path, script: str) -> tuple[float, int, int, float, float]:
    """(wall s, rows, steps, distance m, peak RSS MB) of reading ``path`` in a fresh process
    of the checkout ``root``."""
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", script, str(path)], cwd=root, env=env,
                         check=True, capture_output=True, text=True).stdout.split()  # fmt: skip
    return float(out[0]), int(out[1]), int(out[2]), float(out[3]), float(out[4])


def replay_file(path: Path) -> dict[str, str]:
    """Wall time and peak RSS of summarizing a real recording, per hour of its session."""
    script = _READ_NEW.replace("m.distance_m,", "m.distance_m, m.duration_s,")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", script, str(path)], cwd=ROOT, env=env,
                         check=True, capture_output=True, text=True).stdout.split()  # fmt: skip
    wall, rows, steps, dist = float(out[0]), int(out[1]), int(out[2]), float(out[3])
    hours, rss = float(out[4]) / 3600.0, float(out[5])
    return {
        "file": f"{path} ({path.stat().st_size / 1e6:.1f} MB, {hours * 60:.1f} min, {rows} rows)",
        "summary (ddpc summary / replay --metrics)": (
            f"{wall:.2f} s ({wall / hours:.2f} s per hour), peak RSS {rss:.0f} MB (limit "
            f"{LIMIT_MB:.0f}); steps {steps}, distance {dist:.3f} m; {load()}"
        ),
    }


def main(quick: bool = False, quiet: bool = False) -> dict:
    from tests.bench.bench_console import _v1_record

    real = os.environ.get("EXO_DDPC_REPLAY_FILE")
    if real:
        out = replay_file(Path(real))
        if not quiet:
            print("\n## replay: a real recording read back (summary / --metrics)")
            for k, v in out.items():
                print(f"  {k}: {v}")
        return out

    minutes = 5.0 if quick else float(os.environ.get("EXO_DDPC_REPLAY_MIN", "60"))
    old_min = max(1.0, minutes / 6.0)
    before = os.environ.get("EXO_DDPC_BEFORE")
    out: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as d:
        lean, old = Path(d) / "lean.rrd", Path(d) / "every-state.rrd"
        known = make_lean(lean, minutes * 60.0)
        out["generated"] = (f"{minutes:g} min session, {known['steps']:.0f} steps, "
                            f"{known['distance_m']:.3f} m walked (from every 1 kHz state), "
                            f"recorded in {known['record_s']:.0f} s")  # fmt: skip
        wall, rows, steps, dist, rss = read(lean, ROOT, _READ_NEW)
        per_h = 60.0 / minutes
        out["lean (format 2), this checkout"] = (
            f"{lean.stat().st_size / 1e6:.1f} MB, {rows} rows: {wall:.2f} s ({wall * per_h:.2f} s"
            f" per hour), peak RSS {rss:.0f} MB (limit {LIMIT_MB:.0f}); steps {steps}, "
            f"distance {dist:.3f} m; {load()}")  # fmt: skip
        out["distance: summary - naive 1 kHz path"] = f"{dist - known['distance_m']:+.2e} m"
        out["steps: summary - generated"] = f"{steps - known['steps']:+.0f}"
        if os.environ.get("EXO_DDPC_REPLAY_OLD") == "0":  # the lean file only
            if not quiet:
                print("\n## replay: a session of known length read back (summary / --metrics)")
                for k, v in out.items():
                    print(f"  {k}: {v}")
            return out
        _v1_record(old, old_min * 60.0)
        per_h = 60.0 / old_min
        cases = [("this checkout", ROOT, _READ_NEW)]
        if before:
            cases.append((f"before ({before})", Path(before), _READ_OLD))
        for name, root, script in cases:
            wall, rows, steps, dist, rss = read(old, root, script)
            out[f"every state (format 1, {old_min:g} min), {name}"] = (
                f"{old.stat().st_size / 1e6:.1f} MB: {wall:.2f} s ({wall * per_h:.1f} s per hour),"
                f" peak RSS {rss:.0f} MB; steps {steps}; {load()}")  # fmt: skip
    if not quiet:
        print("\n## replay: a session of known length read back (summary / --metrics)")
        for k, v in out.items():
            print(f"  {k}: {v}")
    return out


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
