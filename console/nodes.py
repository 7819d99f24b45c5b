"""The device and planner nodes as child processes of the console.

Each runs in its own process so the 1 kHz loop and the QP never wait on the console's threads
(nor on each other's); both connect to the console's loopback Zenoh session. Logs go to
``<data>/logs/<name>-<time>.log``; :meth:`NodeProcess.stop` ends a node (SIGTERM, then
SIGKILL after 10 s).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.errors import BridgeError


class NodeProcess:
    """A child process with its log file in ``<data_dir>/logs``."""

    def __init__(self, name: str, cmd: list[str], data_dir: Path) -> None:
        logs = Path(data_dir) / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        self.name = name
        self.log_path = logs / time.strftime(f"{name}-%Y%m%d-%H%M%S.log")
        self._log = open(self.log_path, "wb")  # noqa: SIM115 (closed in stop())
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT)

    def tail(self, n: int = 2000) -> str:
        """The end of the node's log."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_bytes()[-n:].decode(errors="replace")

    def wait_up(self, ready: Callable[[], bool], timeout: float) -> None:
        """Blocks until ``ready()``; raises BridgeError with the log tail on exit/timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if ready():
                return
            if self.proc.poll() is not None:
                raise BridgeError(
                    f"the {self.name} node exited with {self.proc.returncode}; log "
                    f"{self.log_path}:\n{self.tail()}"
                )
            time.sleep(0.05)
        self.stop()
        raise BridgeError(
            f"the {self.name} node is not up after {timeout:g} s; see {self.log_path}"
        )

    def stop(self) -> int:
        """Ends the node and returns its exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
        self._log.close()
        return int(self.proc.returncode)


def sim_node(config: Any, port: int, profile: str) -> NodeProcess:
    """``python -m ddpc sim`` listening on ``tcp/127.0.0.1:port``."""
    cmd = [
        sys.executable, "-m", "ddpc", "sim", "--device-id", config.device_id,
        "--speed", str(config.speed), "--profile", profile,
        "--listen", f"tcp/127.0.0.1:{port}", "--planner-timeout", str(config.planner_timeout),
    ]  # fmt: skip
    return NodeProcess("sim", cmd, config.data_dir)


def planner_node(config: Any, port: int, sim_port: int) -> NodeProcess:
    """``python -m console.planner_host`` listening on ``port``, connected to the sim."""
    cmd = [sys.executable, "-m", "console.planner_host", "--port", str(port),
           "--sim-port", str(sim_port), "--device-id", config.device_id]  # fmt: skip
    return NodeProcess("planner", cmd, config.data_dir)
