"""The whole console stack as an operator runs it, measured from outside: CPU and RSS.

:class:`ConsoleRun` starts ``ddpc console`` as a child process (the console, which itself
starts the sim node and the planner node), opens the page in headless chromium (so the
console pays for a connected client, as with an operator watching) and drives it by
clicking, as a person would. :func:`sample_tree` reads the CPU time and RSS of the
console's process tree with psutil; the figures are CPU seconds per wall second ("cores")
of each process, so a machine shared with other jobs slows the run but does not inflate
them much.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[2]


def _role(proc: psutil.Process, main_pid: int) -> str:
    if proc.pid == main_pid:
        return "console"
    cmd = " ".join(proc.cmdline())
    if " sim " in f" {cmd} " or "ddpc sim" in cmd:
        return "sim"
    if "planner" in cmd:
        return "planner"
    return proc.name()


@dataclass(frozen=True)
class TreeSample:
    """CPU time and RSS of each process of the tree at one instant."""

    t: float
    """Wall clock (time.monotonic) [s]."""
    cpu_s: dict[str, float]
    """Role (console, sim, planner, ...) -> user + system CPU time so far [s]."""
    rss_mb: dict[str, float]
    """Role -> resident set size [MB]."""


def sample_tree(pid: int) -> TreeSample:
    """CPU times and RSS of ``pid`` and its descendants, summed per role."""
    root = psutil.Process(pid)
    procs = [root, *root.children(recursive=True)]
    cpu: dict[str, float] = {}
    rss: dict[str, float] = {}
    for p in procs:
        try:
            with p.oneshot():
                role = _role(p, pid)
                ct = p.cpu_times()
                cpu[role] = cpu.get(role, 0.0) + ct.user + ct.system
                rss[role] = rss.get(role, 0.0) + p.memory_info().rss / 1e6
        except psutil.NoSuchProcess:
            continue
    return TreeSample(time.monotonic(), cpu, rss)


def browser_cpu_s() -> float:
    """User + system CPU time so far of the chromium processes this process started (the
    page's browser: not part of the console's tree, the operator's machine pays it too) [s]."""
    total = 0.0
    for p in psutil.Process().children(recursive=True):
        try:
            if "chrom" in p.name():
                ct = p.cpu_times()
                total += ct.user + ct.system
        except psutil.NoSuchProcess:
            continue
    return total


def cores(a: TreeSample, b: TreeSample) -> dict[str, float]:
    """CPU seconds per wall second of each role between two samples, plus ``total``."""
    wall = b.t - a.t
    out = {k: (b.cpu_s[k] - a.cpu_s.get(k, 0.0)) / wall for k in b.cpu_s}
    out["total"] = sum(out.values())
    return out


@dataclass
class ConsoleRun:
    """``ddpc console`` in a child process, its page in chromium (a context manager)."""

    data_dir: Path
    """Data folder of the run."""
    port: int = 18900
    """Console port [-]."""
    extra: list[str] = field(default_factory=list)
    """More ``ddpc console`` arguments."""
    root: Path = ROOT
    """Checkout to run (another one gives the "before" figures of a comparison)."""
    python: str = sys.executable
    """Its interpreter."""
    proc: subprocess.Popen | None = None
    """The console process (after ``__enter__``)."""
    url: str = ""
    """The page's address."""
    rrd: Path | None = None
    """The session recording."""
    log_path: Path | None = None
    """The console's stdout and stderr."""
    start_s: float = 180.0
    """Wall time allowed for the console to start [s] (a busy machine needs more)."""

    def __enter__(self) -> ConsoleRun:
        cmd = [self.python, "-m", "ddpc", "console", "--data", str(self.data_dir),
               "--port", str(self.port), *self.extra]  # fmt: skip
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(self.root))
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.data_dir / "console-stdout.log"
        self._log = open(self.log_path, "w")  # closed in stop()
        self.proc = subprocess.Popen(cmd, cwd=self.root, env=env, stdout=self._log,
                                     stderr=subprocess.STDOUT, text=True)  # fmt: skip
        end = time.monotonic() + self.start_s
        while time.monotonic() < end:
            text = self.log_path.read_text()
            if self.proc.poll() is not None:
                raise RuntimeError(f"ddpc console exited with {self.proc.returncode}:\n{text}")
            url, rrd = re.search(r"console: (\S+)", text), re.search(r"recording: (\S+)", text)
            if url and rrd:
                self.url, self.rrd = url.group(1), Path(rrd.group(1))
                return self
            time.sleep(0.1)
        self.stop()  # no console left behind
        raise RuntimeError(f"ddpc console did not start within {self.start_s:g} s")

    def stop(self) -> str:
        """SIGTERM, wait, and the rest of the console's output."""
        assert self.proc is not None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=60.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        return self.log_path.read_text()

    def __exit__(self, *exc: object) -> None:
        self.stop()


_T = re.compile(r"\bt\s+([0-9]+\.[0-9]+) s\b")


def device_time(page) -> float | None:
    """The device time the page's status shows (``t 12.34 s``) [s], None if not shown."""
    try:
        text = page.get_by_text(_T).first.inner_text(timeout=60_000)
    except Exception:  # a starved browser: the window is reported without its RTF
        return None
    m = _T.search(text)
    return float(m.group(1)) if m else None


def lighten(page) -> None:
    """Stops the browser drawing the 3D canvas (it still receives every scene update, so the
    console's cost is unchanged; the shared machine's cores stay with the console)."""
    page.add_style_tag(content="canvas { display: none !important; }")


@dataclass(frozen=True)
class Window:
    """One measured stretch of a console run."""

    name: str
    """What the stack did (rest, walking)."""
    cores: dict[str, float]
    """CPU seconds per wall second per role, and ``total``."""
    rss_mb: dict[str, float]
    """RSS per role at the end [MB]."""
    wall_s: float
    """Length of the window [s]."""
    rtf: float | None
    """Device time advanced per wall second (None when the page did not show it)."""
    rrd_mb_per_h: float
    """Growth of the session recording, per hour of this activity [MB/h]."""
    browser_cores: float = float("nan")
    """CPU seconds per wall second of the page's chromium (outside the console's tree)."""


def measure(run: ConsoleRun, page, name: str, seconds: float) -> Window:
    """CPU, RSS, real-time factor and recording growth over ``seconds`` of wall time."""
    assert run.proc is not None and run.rrd is not None
    d0, s0, a = device_time(page), run.rrd.stat().st_size, sample_tree(run.proc.pid)
    c0 = browser_cpu_s()
    time.sleep(seconds)
    b, s1, c1 = sample_tree(run.proc.pid), run.rrd.stat().st_size, browser_cpu_s()
    d1 = device_time(page)
    wall = b.t - a.t
    rtf = (d1 - d0) / wall if d0 is not None and d1 is not None else None
    return Window(name, cores(a, b), b.rss_mb, wall, rtf, (s1 - s0) / 1e6 / wall * 3600,
                  (c1 - c0) / wall)  # fmt: skip
