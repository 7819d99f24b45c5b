"""The simulated exoskeleton node (``ddpc sim``) as a child process of the console.

Run in its own process so the 1 kHz loop has a core of its own and never waits on the
console's threads; it connects to the console's loopback Zenoh session. Its log goes to
``<data>/logs/sim-<time>.log``; :meth:`SimProcess.stop` ends it (SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from core.errors import BridgeError

PLANNER_TIMEOUT = 0.3
"""Planner heartbeat age after which the device stands (PLANNER_LOST) [s]."""


class SimProcess:
    """``python -m ddpc sim`` connected to ``tcp/127.0.0.1:port``."""

    def __init__(self, config: Any, port: int, profile: str) -> None:
        logs = Path(config.data_dir) / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        self.log_path = logs / time.strftime("sim-%Y%m%d-%H%M%S.log")
        cmd = [
            sys.executable, "-m", "ddpc", "sim", "--device-id", config.device_id,
            "--speed", str(config.speed), "--profile", profile,
            "--connect", f"tcp/127.0.0.1:{port}", "--planner-timeout", str(PLANNER_TIMEOUT),
        ]  # fmt: skip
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
                    f"the simulated exoskeleton exited with {self.proc.returncode}; log "
                    f"{self.log_path}:\n{self.tail()}"
                )
            time.sleep(0.05)
        self.stop()
        raise BridgeError(f"no device state within {timeout:g} s; log {self.log_path}")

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
