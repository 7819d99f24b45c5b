"""Conformance check for a device adapter: run it against a live device (simulated or real).

It watches the device's streams for a while and probes it harmlessly (a ping, a stale plan and
garbage that must be rejected and counted), then reports each rule of
``docs/device-interface.md`` as passed or failed. Run it from a second process or machine::

    python -m bridge.conformance --device-id exo1 --connect tls/127.0.0.1:7447

It sends no start, stop or push: a device under test keeps doing what it does. Its probes: a
ping, a stale plan (from the planner process the device follows), a plan from another planner
process, malformed and oversized commands, all of which must be refused and counted. Under the
access policy (:mod:`bridge.access`) it needs two identities from ``--tls-dir``: the operator's
(watching, ping, malformed commands) and the planner's (the plans).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from bridge.client import BridgeClient
from bridge.codec import MsgpackCodec
from bridge.keys import NODE_DEVICE, DeviceKeys
from bridge.limits import COMMAND
from core.types import PlanSegment


@dataclass(frozen=True)
class Check:
    """One rule and its outcome."""

    name: str
    """The rule, in words."""
    passed: bool
    """Whether the device obeyed it."""
    detail: str
    """What was measured."""


@dataclass(frozen=True)
class ConformanceReport:
    """All checks of one run."""

    device_id: str
    """Device under test."""
    checks: tuple[Check, ...]
    """Each rule with its outcome."""

    @property
    def passed(self) -> bool:
        """Whether every check passed."""
        return all(c.passed for c in self.checks)

    def table(self) -> str:
        """Human-readable summary."""
        lines = [f"conformance of device {self.device_id}:"]
        lines += [f"  [{'PASS' if c.passed else 'FAIL'}] {c.name}: {c.detail}" for c in self.checks]
        return "\n".join(lines)


def _stream_checks(states: list, min_rate: float, window: float) -> list[Check]:
    n = len(states)
    rate = n / window
    seq = np.array([s.seq for s in states])
    t = np.array([s.t for s in states])
    mono = bool(n > 1 and (np.diff(seq) > 0).all() and (np.diff(t) > 0).all())
    return [
        Check("state rate", rate >= min_rate, f"{rate:.0f} Hz (>= {min_rate:g} required)"),
        Check("state seq and t strictly increase", mono, f"{n} states"),
    ]


def _counter_grew(client: BridgeClient, name: str, before: int, timeout: float) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        st = client.status(NODE_DEVICE)
        if st is not None and st.counters.get(name, 0) > before:
            return st.counters[name]
        time.sleep(0.02)
    return before


def run_conformance(
    session: zenoh.Session,
    device_id: str,
    window: float = 2.0,
    min_rate: float = 100.0,
    max_heartbeat_gap: float = 0.1,
    plan_session: zenoh.Session | None = None,
) -> ConformanceReport:
    """Watches and probes device ``device_id`` for about ``window`` [s] plus the probes.

    Args:
        session: An open session that reaches the device (the operator's).
        device_id: The device under test.
        window: Observation time [s].
        min_rate: Required state rate [Hz].
        max_heartbeat_gap: Largest allowed gap between device heartbeats [s].
        plan_session: Session that may publish plans (the planner's); None: ``session``.
    """
    keys, codec = DeviceKeys(device_id), MsgpackCodec()
    client = BridgeClient(session, device_id)
    gaps: list[float] = []
    last = [0.0]

    def on_hb(sample: zenoh.Sample) -> None:
        now = time.monotonic()
        if last[0]:
            gaps.append(now - last[0])
        last[0] = now

    hb_sub = session.declare_subscriber(keys.heartbeat(NODE_DEVICE), on_hb)
    checks: list[Check] = []
    try:
        time.sleep(0.3)
        client.drain_states()
        gaps.clear()
        time.sleep(window)
        states = client.drain_states()
        checks += _stream_checks(states, min_rate, window)
        worst = max(gaps) if gaps else float("inf")
        checks.append(
            Check(
                "heartbeat gap",
                worst <= max_heartbeat_gap,
                f"max {worst * 1e3:.1f} ms over {len(gaps)} beats",
            )
        )
        status = client.status(NODE_DEVICE)
        checks.append(
            Check(
                "status with counters",
                status is not None,
                "received" if status else "no status message",
            )
        )
        checks.append(
            Check(
                "no malformed states",
                client.counters.snapshot().get("state_drop_malformed", 0) == 0,
                str(client.counters.snapshot()),
            )
        )
        res = client.send("ping", timeout=0.5)
        checks.append(Check("ping acknowledged", res.ok, f"{res.message!r} in {res.rtt_ms:.1f} ms"))
        checks += _probe_rejections(session, plan_session or session, client, keys, codec, states)
    finally:
        hb_sub.undeclare()
        client.close()
    return ConformanceReport(device_id, tuple(checks))


def _probe_rejections(session, plan_session, client, keys, codec, states) -> list[Check]:
    status = client.status(NODE_DEVICE)
    counters = status.counters if status else {}
    live = status.info.get("planner", "") if status else ""  # the boot the device follows
    out = []
    t = states[-1].t if states else 0.0
    stale = PlanSegment(
        t0=t - 5.0,
        dt=0.02,
        eta=np.zeros((20, 6)),
        mu=np.zeros((20, 4)),
        source="nominal",
        seq=0,
        stamp=t - 5.0,
    )
    before = counters.get("plan_rejected_stale", 0)
    plan_session.put(keys.plan, codec.encode_plan(stale, keys.device_id, live, 0.0))
    after = _counter_grew(client, "plan_rejected_stale", before, 1.0)
    out.append(Check("stale plan rejected and counted", after > before, f"{before} -> {after}"))
    before = counters.get("plan_rejected_boot", 0)
    plan_session.put(keys.plan, codec.encode_plan(stale, keys.device_id, f"{live}-forged", 0.0))
    after = _counter_grew(client, "plan_rejected_boot", before, 1.0)
    out.append(
        Check("plan of another planner process rejected", after > before, f"{before} -> {after}")
    )
    before = counters.get("cmd_drop_malformed", 0)
    for junk in (b"", b"\xff" * 7, b"\x81\xa1v"):
        session.put(keys.cmd, junk)
    after = _counter_grew(client, "cmd_drop_malformed", before + 2, 1.0)
    out.append(
        Check("malformed commands dropped and counted", after >= before + 3, f"{before} -> {after}")
    )
    before = counters.get("cmd_drop_oversize", 0)
    session.put(keys.cmd, b"\x00" * (COMMAND.max_bytes + 1))
    after = _counter_grew(client, "cmd_drop_oversize", before, 1.0)
    out.append(Check("oversized command dropped unread", after > before, f"{before} -> {after}"))
    res = client.send("ping", timeout=0.5)
    out.append(Check("still serving after garbage", res.ok, res.message))
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI: prints the report; exit status 0 only when every check passed."""
    from pathlib import Path

    from bridge.credentials import CertificateFolder, default_tls_dir
    from bridge.session import SessionConfig, open_session

    p = argparse.ArgumentParser(description="conformance check of a device adapter")
    p.add_argument("--device-id", required=True)
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT")
    p.add_argument("--zenoh-config", default=None, metavar="FILE")
    p.add_argument("--tls-dir", type=Path, default=None, metavar="DIR",
                   help="credentials with the operator and planner identities (default "
                        "<data>/tls); --no-auth: plain TCP")  # fmt: skip
    p.add_argument("--no-auth", action="store_true", help="unauthenticated session (plain TCP)")
    p.add_argument("--window", type=float, default=2.0, help="observation time [s]")
    p.add_argument("--min-rate", type=float, default=100.0, help="required state rate [Hz]")
    p.add_argument(
        "--max-heartbeat-gap",
        type=float,
        default=0.1,
        help="largest allowed gap between device heartbeats [s]",
    )
    a = p.parse_args(argv)
    folder = None if a.no_auth else CertificateFolder(a.tls_dir or default_tls_dir())
    connect = tuple(a.connect or (f"{'tcp' if a.no_auth else 'tls'}/127.0.0.1:7447",))

    def config(role: str) -> SessionConfig:
        ident = None if folder is None else folder.identity(role)
        return SessionConfig(
            mode="client", connect=connect, config_file=a.zenoh_config, identity=ident
        )

    with (
        open_session(config("operator"), wait=5.0) as session,
        open_session(config("planner"), wait=5.0) as plans,
    ):
        report = run_conformance(
            session, a.device_id, a.window, a.min_rate, a.max_heartbeat_gap, plans
        )
    print(report.table())
    return 0 if report.passed else 1


if __name__ == "__main__":
    sys.exit(main())
