"""Fuzz-and-flood soak: the MuJoCo device and a planner as processes, a hostile peer flooding
them (:mod:`tests.bench.flood`), and this process as the operator's console.

All of it runs as deployed: mutual TLS with a certificate per role and the access policy (the
default of ``ddpc sim`` and ``ddpc planner``); the flooder holds valid certificates of every
role it floods as (an anonymous peer gets nothing through, tests/test_bridge_auth.py), so what
it sends reaches the nodes' decoders and tests their bounded intake: by default as the planner
and the operator (a buggy or compromised planner PC or tool); with ``roles`` including
"device" also forged states (a stolen device key: the state stream, and with it the e-stop's
latch as the console sees it, is then the attacker's). With ``auth="none"`` the same over
plain TCP.

Timeline: the device walks under the planner (nominal controller: the bridge is under test,
not the planner's tuning); the flood starts once it walks and runs ``duration`` seconds. For
the first ``walk_share`` of it the device must keep walking (or, if the machine starves the
planner past its heartbeat timeout, stand under control); then the console runs e-stop cycles
through the flood: an e-stop (its acknowledgement time and the time until a state with ESTOP
latched arrives), a burst of further e-stops (their acknowledgement times), a reset once the
controlled stop is over, start, walk again. The resident memory of both node processes is
sampled every 0.5 s throughout. Used by ``tests/test_bridge_soak.py`` (slow, asserts) and
``ddpc bench bridge`` (prints the tables).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bridge.client import BridgeClient
from bridge.credentials import ROLES, CertificateFolder
from bridge.session import connector, free_port, open_session
from core.types import Fault
from sim.plant_names import DEFAULT_PLANT

ROOT = Path(__file__).resolve().parents[2]
PLANNER_TIMEOUT = 1.0
"""Planner heartbeat timeout of the device [s] (a loaded 2-core machine starves processes
for hundreds of ms; see tests/test_bridge_procs.py)."""
BURST = 10
"""Further e-stops sent after each latching one [-]."""
PLANT = DEFAULT_PLANT
"""The device's plant (``ddpc sim --plant``; the default preset). Before 0c00472 the realistic
preset saturated hip yaw (LIMIT) and often fell whenever a walk started after standing 0.3 s
or more, which the soak's start always does (``tests/test_sim_walk_after_standing.py``):
``plant="ideal"`` tells the bridge's part from the plant's."""
START_S = 180.0
"""Wall time allowed for the node processes to come up [s] (imports and the MuJoCo model take
minutes on a 2-core machine with a load of 30)."""


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` [MB] (NaN once it has exited)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


@dataclass
class SoakResult:
    """What the soak measured."""

    rss: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    """Per node: (seconds since the flood began, RSS [MB])."""
    latch_ms: list[float] = field(default_factory=list)
    """Per e-stop cycle: send to the first state with ESTOP latched seen by the console [ms]."""
    ack_ms: list[float] = field(default_factory=list)
    """Every e-stop: send to acknowledgement [ms]."""
    unacked: int = 0
    """E-stops without an acknowledgement within 10 s [-]."""
    walked_steps: int = 0
    """Steps walked during the walking part of the flood [-]."""
    modes: set[str] = field(default_factory=set)
    """Device modes seen during the whole flood."""
    walk_modes: set[str] = field(default_factory=set)
    """Device modes seen during the walking part."""
    faults_seen: int = 0
    """OR of the fault bits of every state seen during the walking part [-]."""
    device: dict = field(default_factory=dict)
    """The device's last status counters."""
    planner: dict = field(default_factory=dict)
    """The planner's last status counters."""
    flood: dict = field(default_factory=dict)
    """The flooder's report (messages, bytes, rate)."""
    cycles: int = 0
    """E-stop cycles completed [-]."""
    reports: dict[str, dict] = field(default_factory=dict)
    """The nodes' --report files (written at their exit)."""
    forged_states: int = 0
    """States the console received that were not the device's (the flood's) [-]."""
    notes: list[str] = field(default_factory=list)
    """Anything that went wrong, in words."""
    plant: str = ""
    """The device's plant preset."""

    def growth_mb(self, node: str, warmup: float = 10.0) -> float:
        """RSS at the end minus RSS ``warmup`` [s] into the flood [MB]."""
        pts = [(t, m) for t, m in self.rss.get(node, []) if np.isfinite(m)]
        base = [m for t, m in pts if t >= warmup]
        return base[-1] - base[0] if len(base) > 1 else float("nan")

    def late_growth_mb(self, node: str) -> float:
        """RSS at the end minus RSS at the middle of the sampled time [MB]: the growth after
        warm-up wherever the flood's start fell (a loaded machine starts the flooder late)."""
        pts = [(t, m) for t, m in self.rss.get(node, []) if np.isfinite(m)]
        if len(pts) < 2:
            return float("nan")
        mid = pts[-1][0] / 2.0
        return pts[-1][1] - next(m for t, m in pts if t >= mid)


def _wait(pred, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.002)
    return pred()


class _Sampler(threading.Thread):
    def __init__(self, pids: dict[str, int], res: SoakResult, t0: float) -> None:
        super().__init__(daemon=True)
        self.pids, self.res, self.t0 = pids, res, t0
        self.stop = threading.Event()
        for name in pids:
            res.rss[name] = []

    def run(self) -> None:
        while not self.stop.wait(0.5):
            now = time.monotonic() - self.t0
            for name, pid in self.pids.items():
                self.res.rss[name].append((now, rss_mb(pid)))


class _Device(threading.Thread):
    """The device's own state stream as the console sees it, told apart from the flood's
    forged states (the state carries no boot id, so without authentication any peer can
    publish "states"): a state counts when its seq and time follow the last genuine one."""

    def __init__(self, client: BridgeClient) -> None:
        super().__init__(daemon=True)
        self.client, self.stop = client, threading.Event()
        self.latest = client.latest_state()
        self.forged = 0

    def run(self) -> None:
        while not self.stop.wait(0.002):
            for st in self.client.drain_states():
                last = self.latest
                if last.seq < st.seq <= last.seq + 20_000 and 0 <= st.t - last.t < 20.0:
                    self.latest = st
                else:
                    self.forged += 1


def _estop_cycle(client: BridgeClient, dev: _Device, res: SoakResult) -> None:
    mark = dev.latest.seq
    t0 = time.perf_counter()
    r = client.estop(timeout=10.0)
    if r.acked:
        res.ack_ms.append(r.rtt_ms)
    res.unacked += not r.acked
    if _wait(lambda: (st := dev.latest).seq > mark and st.faults & Fault.ESTOP, 10.0):
        res.latch_ms.append((time.perf_counter() - t0) * 1e3)
    else:
        res.notes.append("an e-stop never showed in the state stream within 10 s")
    for _ in range(BURST):
        time.sleep(0.03)
        r = client.estop(timeout=10.0)
        if r.acked:
            res.ack_ms.append(r.rtt_ms)
        res.unacked += not r.acked


def _recover(client: BridgeClient, dev: _Device, res: SoakResult) -> None:
    """Waits out the controlled stop, resets and starts again (a refusal is noted)."""
    time.sleep(2.5)  # end of step, closing step, stand (the device refuses a reset before)
    reset = client.send("reset", timeout=2.0)
    end = time.monotonic() + 30.0  # a starved device steps slowly
    while not reset.ok and time.monotonic() < end:
        time.sleep(0.5)
        reset = client.send("reset", timeout=2.0)
    started = client.send("start", timeout=2.0)
    if not (reset.ok and started.ok):
        st, status = dev.latest, client.status("device")
        intake = {k: v for k, v in (status.counters if status else {}).items()
                  if k.startswith(("cmd_refused", "cmd_drop_rate", "cmd_start", "cmd_reset"))}
        res.notes.append(f"reset/start after an e-stop: {reset.message!r}, {started.message!r} "
                         f"(mode {st.mode}, faults 0x{st.faults:x}; device intake {intake})")
    time.sleep(1.5)


def run_soak(
    duration: float = 60.0,
    walk_share: float = 0.6,
    tmp: Path | None = None,
    flood: bool = True,
    auth: str = "tls",
    roles: str = "planner,operator",
    plant: str = PLANT,
) -> SoakResult:
    """Runs the soak (see the module docstring); ``duration`` [s] of flood; ``auth`` "tls"
    (the default deployment, credentials made in ``tmp``) or "none" (plain TCP); ``roles``
    that flood under TLS (add "device" for forged states: a stolen device key); ``plant`` of the
    device (:data:`PLANT`)."""
    port = free_port()
    dev_id = f"soak{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    tmp = Path(tmp or tempfile.mkdtemp(prefix="soak-"))
    common = ["--port", str(port), "--device-id", dev_id]
    operator, flood_auth = None, []
    if auth == "tls":
        folder = CertificateFolder(tmp / "tls")
        ids = {r: folder.identity(r) for r in ROLES}  # all made before the nodes start
        operator = ids["operator"]
        common += ["--tls-dir", str(folder.folder)]
        flood_auth = ["--tls-dir", str(folder.folder), "--roles", roles]
    else:
        common += ["--auth", "none"]
    py = [sys.executable, "-m"]
    kw = {"env": env, "cwd": ROOT, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs: list[subprocess.Popen] = []
    res = SoakResult(plant=plant)
    flood_rep, dev_rep, pl_rep = (tmp / f"{n}-{port}.json" for n in ("flood", "dev", "pl"))
    sess = client = sampler = None
    try:
        sim = subprocess.Popen([*py, "ddpc", "sim", *common, "--planner-timeout",
                                str(PLANNER_TIMEOUT), "--plant", plant, "--report",
                                str(dev_rep)], **kw)  # fmt: skip
        procs.append(sim)
        sess = open_session(connector(port, operator, mode="client"), wait=START_S)
        client = BridgeClient(sess, dev_id)
        planner = subprocess.Popen([*py, "ddpc", "planner", *common, "--controller", "nominal",
                                    "--report", str(pl_rep)], **kw)  # fmt: skip
        procs.append(planner)
        if not _wait(lambda: client.peer("planner").alive and client.latest_state(), START_S):
            raise RuntimeError(f"the nodes did not come up within {START_S:g} s")
        for _ in range(10):  # a planner still loading may miss its first beats: reset, retry
            time.sleep(2.0)
            client.send("reset", timeout=5.0)
            started = client.send("start", timeout=5.0)
            if started.ok and _wait(lambda: client.latest_state().mode == "walking", 30.0):
                break
        else:
            dev = client.status("device")
            info = (dev.info, dev.counters) if dev else ()
            raise RuntimeError(f"the device did not start walking: {started.message}; {info}")
        t0 = time.monotonic()
        sampler = _Sampler({"device": sim.pid, "planner": planner.pid}, res, t0)
        sampler.start()
        flood_cmd = [*py, "tests.bench.flood", "--device-id", dev_id, "--connect",
                     f"{'tls' if operator else 'tcp'}/127.0.0.1:{port}", *flood_auth,
                     "--duration", str(duration if flood else 0.0),
                     "--report", str(flood_rep)]  # fmt: skip
        flood_err = open(tmp / f"flood-{port}.err", "w")  # noqa: SIM115 (closed below)
        flooder = subprocess.Popen(flood_cmd, **{**kw, "stderr": flood_err})
        procs.append(flooder)
        dev = _Device(client)
        dev.start()
        step0 = dev.latest.step_index
        walk_end = t0 + walk_share * duration
        while time.monotonic() < walk_end:
            st = dev.latest
            res.modes.add(st.mode)
            res.faults_seen |= st.faults
            time.sleep(0.01)
        res.walk_modes = set(res.modes)
        res.walked_steps = dev.latest.step_index - step0
        while time.monotonic() < t0 + duration - 5.0:
            res.modes.add(dev.latest.mode)
            _estop_cycle(client, dev, res)  # walking or, after a loss, standing: it must latch
            res.cycles += 1
            _recover(client, dev, res)
        res.forged_states = dev.forged
        dev.stop.set()
        flooder.wait(timeout=duration + 60)
        flood_err.close()
        res.flood = json.loads(flood_rep.read_text()) if flood_rep.exists() else {}
        if flooder.returncode:
            tail = (tmp / f"flood-{port}.err").read_text().strip().splitlines()[-1:]
            res.notes.append(f"the flooder failed (exit {flooder.returncode}): {tail}")
    finally:
        if sampler is not None:
            sampler.stop.set()
        if client is not None:
            client.close()
        if sess is not None:
            sess.close()
        for p in procs:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    for node, path in (("device", dev_rep), ("planner", pl_rep)):  # written at their exit
        if path.exists():
            res.reports[node] = rep = json.loads(path.read_text())
            setattr(res, node, rep.get("counters", {}))
    return res


def distribution(ms: list[float]) -> str:
    """median / p99 / max [ms] and count."""
    if not ms:
        return "none"
    a = np.asarray(ms)
    return (f"median {np.median(a):.1f} ms, p99 {np.percentile(a, 99):.1f} ms, "
            f"max {a.max():.1f} ms (n={a.size})")  # fmt: skip


def report(res: SoakResult) -> str:
    """The soak's figures in words (memory per node, e-stop latencies, refusals)."""
    lines = []
    for node, pts in res.rss.items():
        mem = [m for _, m in pts if np.isfinite(m)]
        if mem:
            lines.append(
                f"{node} RSS: start {mem[0]:.1f} MB, max {max(mem):.1f} MB, end {mem[-1]:.1f} "
                f"MB, growth in the second half {res.late_growth_mb(node):+.1f} MB"
            )
            series = " ".join(f"{t:.0f}s:{m:.0f}" for t, m in pts[::10] if np.isfinite(m))
            lines.append(f"  {node} RSS every 5 s [MB]: {series}")
    lines.append(f"plant: {res.plant}")
    lines.append(f"e-stop latched (state seen): {distribution(res.latch_ms)}")
    lines.append(f"e-stop acknowledged: {distribution(res.ack_ms)}; unacked {res.unacked}")
    f = res.flood
    lines.append(
        f"flood: {f.get('messages', 0)} messages, {f.get('bytes', 0) / 1e6:.0f} MB, "
        f"{f.get('rate_per_s', 0):.0f}/s; walked {res.walked_steps} steps in the walking part; "
        f"{res.cycles} e-stop cycles; modes {sorted(res.modes)}"
    )
    drops = {k: v for k, v in sorted(res.device.items())
             if "drop" in k or "rejected" in k or "refused" in k or "other_boot" in k}  # fmt: skip
    lines.append(f"device refused: {drops}")
    pdrops = {k: v for k, v in sorted(res.planner.items()) if "drop" in k or "refused" in k}
    lines.append(f"planner refused: {pdrops}")
    lines.append(f"walking part: modes {sorted(res.walk_modes)}, faults seen "
                 f"0x{res.faults_seen:x}; forged states seen by the console "
                 f"{res.forged_states}")  # fmt: skip
    d = res.reports.get("device", {})
    lines.append(f"device: planner heartbeat max gap {d.get('planner_hb_max_gap_s', 0) * 1e3:.0f}"
                 f" ms, planner lost {res.device.get('planner_lost', 0)}x, tick max "
                 f"{d.get('tick_max_s', 0) * 1e3:.0f} ms, {res.device.get('lag_resync', 0)} "
                 f"pacing resyncs, {d.get('t', 0):.1f} s of device time")  # fmt: skip
    lines += [f"note: {n}" for n in res.notes]
    return "\n".join(lines)


if __name__ == "__main__":
    dur = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    kind = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("plant=")), PLANT)
    print(report(run_soak(dur, flood="noflood" not in sys.argv, plant=kind)))
