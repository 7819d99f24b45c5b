"""The real simulated exoskeleton and planner as separate processes over Zenoh (slow).

Each case walks the MuJoCo exoskeleton in real time (``ddpc sim`` paced to the wall clock) and
reads the device's JSON report at exit (walk metrics, counters, modes seen).
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.session import free_port

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


class Pair:
    """``ddpc sim`` and ``ddpc planner`` processes on one loopback port."""

    def __init__(self, tmp: Path):
        self.port, self.tmp, self.procs = free_port(), tmp, []
        self.device_id = f"s{self.port}"

    def spawn(self, node: str, *extra: str, report: str | None = None) -> subprocess.Popen:
        cmd = [
            sys.executable,
            "-m",
            "ddpc",
            node,
            "--port",
            str(self.port),
            "--device-id",
            self.device_id,
            *extra,
        ]
        if report:
            cmd += ["--report", str(self.tmp / report)]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        p = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        self.procs.append(p)
        return p

    def report(self, name: str) -> dict:
        return json.loads((self.tmp / name).read_text())

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            if p.stderr:
                p.stderr.close()


@pytest.fixture
def pair(tmp_path):
    p = Pair(tmp_path)
    yield p
    p.close()


def _in_process(duration: float = 11.0, planner=None) -> dict:
    from sim.exoskeleton import SimulatedExoskeleton
    from sim.walk_session import SessionConfig, walk_session

    exo = SimulatedExoskeleton("default")
    return walk_session(exo, SessionConfig(duration=duration), planner=planner).as_dict()


def _assert_same_walk(bridge: dict, ref: dict) -> None:
    assert bridge["fell"] is ref["fell"] is False
    assert bridge["steps"] == ref["steps"]
    assert bridge["step_length_mean"] == pytest.approx(ref["step_length_mean"], abs=0.003)
    assert bridge["cop_offset_mean"] == pytest.approx(ref["cop_offset_mean"], abs=0.003)
    assert bridge["tracking_error"] == pytest.approx(ref["tracking_error"], rel=0.15)


def test_standalone_sim_over_bridge_walks_like_in_process(pair):
    dev = pair.spawn("sim", "--standalone", "--autostart", "--duration", "11", report="d.json")
    assert dev.wait(timeout=60) == 0, dev.stderr.read()
    rep = pair.report("d.json")
    assert rep["mode"] == "walking" and rep["faults"] == 0
    assert rep["counters"]["state_tx"] >= 11000
    _assert_same_walk(rep["metrics"], _in_process())
