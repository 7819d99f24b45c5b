"""How fast ``ddpc console``, ``ddpc sim`` and ``ddpc planner`` end after SIGTERM or SIGINT:
the command's own exit and the moment its whole process tree is gone, and whether the
console's session recording is closed and valid (``rerun rrd stats`` reads it).

Each command is started for real (the console on the simulated stack: its two nodes and the
planner's gait worker are its children), given a few seconds up, then signalled. The target
is 2 s for the whole tree. Takes minutes (the console's start dominates).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil

from bridge.session import free_port
from tests.bench.common import load_average, print_table, summarize

ROOT = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).with_name("rerun")


def _start(cmd: list[str], ready: str, env: dict) -> tuple[subprocess.Popen, list[str]]:
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         cwd=ROOT, env=env)  # fmt: skip
    lines: list[str] = []
    for line in p.stdout:
        lines.append(line)
        if re.search(ready, line):
            break
    threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True).start()
    return p, lines


def _stop(p: subprocess.Popen, sig: int) -> tuple[float, float, int]:
    """(own exit [s], whole tree gone [s], processes still alive after 30 s)."""
    kids = psutil.Process(p.pid).children(recursive=True)
    t0 = time.perf_counter()
    p.send_signal(sig)
    p.wait(60)
    own = time.perf_counter() - t0
    _, alive = psutil.wait_procs(kids, timeout=30)
    tree = time.perf_counter() - t0
    for q in alive:
        q.kill()
    return own, tree, len(alive)


def _valid_rrd(lines: list[str]) -> bool:
    m = next((re.search(r"recording: (\S+)", x) for x in lines if "recording:" in x), None)
    if m is None:
        return False
    res = subprocess.run([str(RERUN), "rrd", "stats", m.group(1)], capture_output=True, timeout=120)
    return res.returncode == 0


def main(quick: bool = False, quiet: bool = False) -> dict:
    n = 1 if quick else 2
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    py = [sys.executable, "-m", "ddpc"]
    rows, out = [], {"load average at start": load_average()}
    with tempfile.TemporaryDirectory() as d:
        for sig in (signal.SIGTERM, signal.SIGINT):
            name = signal.Signals(sig).name
            samples: dict[str, list[tuple[float, float, int]]] = {}
            valid = []
            for _ in range(n):
                port = free_port()
                p, lines = _start([*py, "console", "--data", d, "--port", str(port)],
                                  r"recording: ", env)  # fmt: skip
                time.sleep(3.0)
                samples.setdefault("ddpc console", []).append(_stop(p, sig))
                valid.append(_valid_rrd(lines))
                port = free_port()
                tls = ["--port", str(port), "--tls-dir", f"{d}/tls"]  # mutual TLS, loopback
                sim, _ = _start([*py, "sim", "--standalone", *tls], r"up \(boot", env)
                pl, _ = _start([*py, "planner", "--controller", "nominal", *tls], r"up \(boot", env)
                time.sleep(3.0)
                samples.setdefault("ddpc planner", []).append(_stop(pl, sig))
                samples.setdefault("ddpc sim", []).append(_stop(sim, sig))
            for cmd, got in samples.items():
                own = np.array([g[0] for g in got]) * 1e3
                tree = np.array([g[1] for g in got]) * 1e3
                left = sum(g[2] for g in got)
                rows.append(summarize(f"{cmd} {name}", "own exit", f"{len(got)} runs", own))
                rows.append(summarize(f"{cmd} {name}", "tree gone", f"{left} left alive", tree))
            out[f"console recording valid after {name}"] = f"{sum(valid)}/{len(valid)}"
    out["load average at end"] = load_average()
    if not quiet:
        print_table("Shutdown after a signal [ms]", rows, {k: str(v) for k, v in out.items()})
    out.update({f"{r.case} [{r.impl}]": r.as_dict() for r in rows})
    return out


if __name__ == "__main__":
    main()
