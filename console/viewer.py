"""The Rerun web viewer as a managed child process, bound to loopback.

Runs the native ``rerun`` binary shipped in the rerun-sdk wheel directly (killing the Python
console-script wrapper would orphan it), so :meth:`WebViewer.stop` ends the real process.
"""

from __future__ import annotations

import socket
import subprocess
import time
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

from core.errors import ConfigError, DataError


def rerun_binary() -> Path:
    """Path of the native viewer inside the installed ``rerun_cli`` package."""
    import rerun_cli

    path = Path(rerun_cli.__file__).resolve().parent / "rerun"
    if not path.is_file():
        raise ConfigError(f"the rerun viewer binary is missing at {path}; reinstall rerun-sdk")
    return path


@dataclass(frozen=True)
class ViewerConfig:
    """Where the web viewer listens."""

    grpc_port: int = 9876
    """Port of the viewer's data (gRPC) server on 127.0.0.1 [-]."""
    web_port: int = 9090
    """Port of the web page on 127.0.0.1 [-]."""
    host: str = "127.0.0.1"
    """Interface to bind (loopback unless asked otherwise)."""


def _wait_port(host: str, port: int, timeout: float, proc: subprocess.Popen) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise ConfigError(f"the rerun viewer exited with {proc.returncode} (port busy?)")
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.05)
    raise ConfigError(f"the rerun viewer did not open {host}:{port} within {timeout:g} s")


class WebViewer:
    """``rerun --serve-web`` on recordings plus a layout; a context manager."""

    def __init__(self, files: list[Path], config: ViewerConfig | None = None) -> None:
        self.config = cfg = config or ViewerConfig()
        for f in files:
            if not f.is_file():
                raise DataError(f"{f} does not exist; pass a session .rrd (and a .rbl layout)")
        cmd = [
            str(rerun_binary()), "--serve-web", "--bind", cfg.host, "--port", str(cfg.grpc_port),
            "--web-viewer-port", str(cfg.web_port), *map(str, files),
        ]  # fmt: skip
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            _wait_port(cfg.host, cfg.web_port, 20.0, self.proc)
        except ConfigError:
            self.stop()
            raise

    @property
    def url(self) -> str:
        """Address of the web viewer, connected to this viewer's data server."""
        data = f"rerun+http://{self.config.host}:{self.config.grpc_port}/proxy"
        return f"http://{self.config.host}:{self.config.web_port}/?url={urllib.parse.quote(data)}"

    def stop(self) -> int:
        """Terminates the viewer (kills it after 5 s) and returns its exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)
        if self.proc.stderr is not None:
            self.proc.stderr.close()
        return int(self.proc.returncode)

    def __enter__(self) -> WebViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
