"""How fast ``ddpc console``, ``ddpc sim`` and ``ddpc planner`` end after SIGTERM or SIGINT:
the command's own exit and the moment its whole process tree is gone, and whether the
console's session recording is closed and valid (``rerun rrd stats`` reads it).

Each command is started for real (the console on the simulated stack: its two nodes and the
planner's gait worker are its children), given a few seconds up, then signalled; the console
once more with its page open in chromium and the device walking (where chromium is
installed). The target is 2 s for the whole tree. "Gone" means exited: a zombie counts, since
an orphan waits for PID 1 to reap it (up to ~2 s in this machine's container init, measured:
the nodes' helpers exited 36 ms after the signal and were reaped at 1.2 s). Takes minutes
(the console's start dominates).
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
from tests.browser.harness import CHROMIUM
from tests.waiting import wait_exited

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
    alive = wait_exited(kids, timeout=30)  # a zombie has exited: its reaping is PID 1's time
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


def _busy_console(sig: int, d: str) -> tuple[tuple[float, float, int], str, bool]:
    """The console as an operator leaves it: its page open in chromium and the device
    walking for 10 s, then ``sig``. Returns ``_stop``'s figures, the mode the page showed
    just before the signal and the recording's validity."""
    from tests.bench.bench_soak import _status
    from tests.bench.stack_load import ConsoleRun, lighten
    from tests.browser.harness import browser_page

    run = ConsoleRun(Path(d), port=free_port(), start_s=300.0)
    with run, browser_page(run.url, 1100, 760, timeout_s=300) as page:
        page.get_by_role("button", name="E-STOP").wait_for()
        lighten(page)
        time.sleep(5.0)  # the page's first updates
        page.get_by_role("button", name="Start walking").click()
        end = time.monotonic() + 120.0
        while _status(page)[0] != "walking" and time.monotonic() < end:
            time.sleep(0.5)
        time.sleep(10.0)
        mode = _status(page)[0]
        got = _stop(run.proc, sig)
    return got, mode, _valid_rrd([f"recording: {run.rrd}"])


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
            if Path(CHROMIUM).exists():
                got, mode, ok = _busy_console(sig, f"{d}/busy-{name}")
                rows.append(summarize(f"ddpc console {name}, walking, page open", "own exit",
                                      "1 run", np.array([got[0] * 1e3])))  # fmt: skip
                rows.append(
                    summarize(
                        f"ddpc console {name}, walking, page open",
                        "tree gone",
                        f"{got[2]} left alive",
                        np.array([got[1] * 1e3]),
                    )
                )
                out[f"busy console: mode at {name} / recording valid"] = f"{mode} / {ok}"
    out["load average at end"] = load_average()
    if not quiet:
        print_table("Shutdown after a signal [ms]", rows, {k: str(v) for k, v in out.items()})
    out.update({f"{r.case} [{r.impl}]": r.as_dict() for r in rows})
    return out


if __name__ == "__main__":
    main()
