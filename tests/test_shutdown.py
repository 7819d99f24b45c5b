"""``ddpc console``, ``ddpc sim`` and ``ddpc planner`` end on SIGTERM and on SIGINT: exit
status 0, every child process gone, the console's session recording closed and readable by
``rerun rrd stats``. How fast is measured in ``ddpc bench shutdown`` (target 2 s); here a
generous bound only catches a hang."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from bridge.session import free_port
from tests.waiting import wait_exited

ROOT = Path(__file__).resolve().parents[1]
RERUN = Path(sys.executable).with_name("rerun")
HANG = 30.0
"""Wall time after the signal past which a process counts as hung [s] (not the target)."""
SIGNALS = pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["TERM", "INT"])


def _start(cmd: list[str], ready: str, timeout: float = 300.0):
    """Starts ``python -m ddpc CMD`` and waits for a line matching ``ready``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "ddpc", *cmd], cwd=ROOT, env=env, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    lines: list[str] = []
    found = threading.Event()

    def read() -> None:
        for line in p.stdout:
            lines.append(line)
            if re.search(ready, line):
                found.set()

    threading.Thread(target=read, daemon=True).start()
    if not found.wait(timeout):
        p.kill()
        pytest.fail(f"{cmd[0]} did not print {ready!r} in {timeout} s:\n{''.join(lines)}")
    return p, lines


def _signal_and_wait(p: subprocess.Popen, sig: int) -> list[psutil.Process]:
    """Sends ``sig``; returns the children still alive once the process exited."""
    kids = psutil.Process(p.pid).children(recursive=True)
    p.send_signal(sig)
    assert p.wait(HANG) == 0
    alive = wait_exited(kids, timeout=HANG)
    for q in alive:
        q.kill()
    return alive


def _recording(lines: list[str]) -> Path:
    m = next(re.search(r"recording: (\S+)", x) for x in lines if "recording:" in x)
    return Path(m.group(1))


def _readable(rrd: Path) -> None:
    res = subprocess.run([str(RERUN), "rrd", "stats", str(rrd)], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert "num_chunks" in res.stdout + res.stderr


@SIGNALS
def test_fake_console_ends_on_a_signal_with_its_recording(tmp_path, sig):
    p, lines = _start(["console", "--fake", "--data", str(tmp_path), "--port",
                       str(free_port())], r"recording: ")  # fmt: skip
    time.sleep(1.0)
    assert _signal_and_wait(p, sig) == []
    assert any("shutdown took" in x for x in lines), "".join(lines)
    _readable(_recording(lines))


@pytest.mark.slow
@SIGNALS
def test_console_ends_with_its_nodes_on_a_signal(tmp_path, sig):
    """The real stack: the sim and planner nodes (and the planner's gait worker) end too."""
    p, lines = _start(["console", "--data", str(tmp_path), "--port", str(free_port())],
                      r"recording: ")  # fmt: skip
    kids = psutil.Process(p.pid).children(recursive=True)
    assert len(kids) >= 2, [k.cmdline() for k in kids]  # the two nodes at least
    time.sleep(2.0)
    assert _signal_and_wait(p, sig) == []
    _readable(_recording(lines))


@pytest.mark.slow
@SIGNALS
def test_sim_and_planner_end_on_a_signal(tmp_path, sig):
    port = str(free_port())
    tls = ["--port", port, "--tls-dir", str(tmp_path / "tls")]
    sim, _ = _start(["sim", "--standalone", *tls], r"up \(boot")
    planner, _ = _start(["planner", "--controller", "nominal", *tls], r"up \(boot")
    time.sleep(1.0)
    assert _signal_and_wait(planner, sig) == []
    assert _signal_and_wait(sim, sig) == []
