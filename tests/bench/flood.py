"""A hostile or broken peer: floods every key of one device with random, mutated and forged
messages::

    python -m tests.bench.flood --device-id ID --connect tls/127.0.0.1:PORT --tls-dir DIR

publishes as fast as it can with zenoh and msgspec: random bytes and mutated valid messages on
every key, oversized messages, plans forged from the live planner's boot id (learnt from its
heartbeat) with the CoM 2 m away or dt = 1e9 and heartbeats under that boot id claiming a
failing QP (unsigned: :mod:`bridge.signing`), plausible plans from other boots, heartbeats of
other boots claiming a failing QP, states with sequence numbers 3e9 apart (the memory attack on
the planner), a command flood (pings, refused pushes of 1e6 N, profile paths, step lengths of
0.10-0.14 m) and garbage on the E-STOP lane.

Under the default mutual TLS and access policy an anonymous peer gets nothing through
(tests/test_bridge_auth.py), so the flood that tests the nodes' bounded intake comes from
peers that hold valid certificates (a buggy or compromised tool): with ``--tls-dir`` it opens
one session per role of ``--roles`` and sends each message with the role that may publish its
key (:data:`bridge.access.PUBLISHES`; plans and planner heartbeats as the planner, commands and
the lane as the operator; states as the device only with ``--roles ...,device``: a stolen
device key, after which the state stream itself is the attacker's). Messages of roles not
flooding are left out. Without ``--tls-dir``: one plain TCP session
(nodes started with ``--auth none``). It sends no valid start, stop, e-stop, reset or push a
device would obey: the soak checks that the device keeps walking through everything it must
refuse. Writes a JSON report of what it sent.
"""

from __future__ import annotations

import argparse
import json
import random
import time
from pathlib import Path

import msgspec
import numpy as np
import zenoh

from bridge import schema as s
from bridge.access import PUBLISHES
from bridge.codec import MsgpackCodec
from bridge.keys import DeviceKeys
from core.types import ExoState, PlanSegment

CODEC = MsgpackCodec()


def _mutate(rng: random.Random, raw: bytes) -> bytes:
    b = bytearray(raw)
    for _ in range(rng.randint(1, 6)):
        op = rng.random()
        if op < 0.5 and b:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif op < 0.75:
            b = b[: rng.randrange(len(b) + 1)]
        else:
            i = rng.randrange(len(b) + 1)
            b[i:i] = rng.randbytes(rng.randint(1, 16))
    return bytes(b)


def _plan(device: str, boot: str, t: float, seq: int, offset: float, dt: float) -> bytes:
    eta = np.tile([0.0, 0.08 + offset, 0.83, 0.0, -0.08 + offset, 0.83], (20, 1))
    seg = PlanSegment(t0=t, dt=dt, eta=eta, mu=np.zeros((20, 4)), source="ddpc", seq=seq,
                      stamp=t)  # fmt: skip
    return CODEC.encode_plan(seg, device, boot, 0.1)


def _cmd(device: str, cid: int, kind: str, **kw) -> bytes:
    return CODEC.dumps(s.CommandWire(v=1, device=device, id=cid, kind=kind, sender="flood", **kw))


def pool(device: str, seed: int, n: int = 3000) -> list[tuple[str, bytes]]:
    """(key, payload) pairs: garbage, mutations and forgeries that need no live knowledge."""
    rng = random.Random(seed)
    k = DeviceKeys(device)
    hb = CODEC.dumps(s.HeartbeatWire(v=1, device=device, node="planner", boot="forged", seq=1,
                                     wall=0.0, t=0.0, mode="planning", faults=64))  # fmt: skip
    valid = {
        k.state: CODEC.encode_state(ExoState(t=1.0, seq=1), device),
        k.plan: _plan(device, "forged", 1.0, 1, 0.0, 0.02),
        k.cmd: _cmd(device, 1, "ping"),
        k.lane: _cmd(device, 1, "ping"),  # only estop and stop travel there: refused
        k.heartbeat("planner"): hb,
        k.status("planner"): CODEC.dumps(
            s.StatusWire(
                v=1,
                device=device,
                node="planner",
                boot="forged",
                seq=1,
                wall=0.0,
                t=0.0,
                mode="planning",
                faults=0,
                info={"controller": "lip"},
            )
        ),
        k.planner_cmd: CODEC.dumps(
            s.PlannerCommandWire(v=1, device=device, id=1, kind="apply", args={"profile": "/x"})
        ),
    }
    keys = list(valid)
    out: list[tuple[str, bytes]] = []
    for i in range(n):
        key = rng.choice(keys)
        r = rng.random()
        if r < 0.25:
            out.append((key, rng.randbytes(rng.randint(0, 1500))))
        elif r < 0.6:
            out.append((key, _mutate(rng, valid[key])))
        elif r < 0.62:
            out.append((key, b"\x00" * rng.choice((2100, 4100, 70_000))))
        elif r < 0.75:
            out.append((k.heartbeat("planner"), hb))
        elif r < 0.8:
            q = rng.choice((1, 3_000_000_001, rng.randrange(2**62)))
            out.append((k.state, CODEC.encode_state(ExoState(t=q * 1e-3 % 1e5, seq=q), device)))
        else:
            kind = rng.choice(("ping", "push", "profile", "set_step_length"))
            kw = {
                "push": {"value": 1e6, "duration": 100.0},
                "profile": {"profile": rng.choice(("/bin/ls", "/dev/zero", "../default"))},
                "set_step_length": {"value": rng.uniform(0.10, 0.14)},
            }.get(kind, {})
            out.append((k.cmd, _cmd(device, 10_000 + i, kind, **kw)))
    return out


def _session(connect: str, tls: dict | None) -> zenoh.Session:
    zc = zenoh.Config()
    zc.insert_json5("mode", '"client"')
    zc.insert_json5("connect/endpoints", json.dumps([connect]))
    zc.insert_json5("scouting/multicast/enabled", "false")
    if tls is not None:
        zc.insert_json5("transport/link/tls", json.dumps(tls))
    return zenoh.open(zc)


def _role_sessions(
    connect: str, tls_dir: str | None, roles: tuple[str, ...]
) -> dict[str, zenoh.Session]:
    """One session per role of ``roles`` (mutual TLS from ``tls_dir``), or one plain session
    as "any"."""
    if tls_dir is None:
        return {"any": _session(connect, None)}
    from bridge.access import tls_section
    from bridge.credentials import CertificateFolder

    folder, out = CertificateFolder(Path(tls_dir)), {}
    for role in roles:
        out[role] = _session(connect, tls_section(folder.identity(role, create=False)))
    return out


def owner(device: str, key: str, sessions: dict[str, zenoh.Session]) -> zenoh.Session | None:
    """The session whose role may publish ``key``; None if that role is not flooding."""
    if "any" in sessions:
        return sessions["any"]
    sub = key.removeprefix(f"exo/{device}/")
    role = next((r for r, subs in PUBLISHES.items() if sub in subs), "device")
    return sessions.get(role)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="flood a device's keys")
    p.add_argument("--device-id", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--tls-dir", default=None, help="credentials: flood with --roles")
    p.add_argument("--roles", default="planner,operator",
                   help="roles that flood (with --tls-dir): planner, operator, device (device: "
                        "forged states, what only a stolen device key allows)")  # fmt: skip
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--report", default=None)
    a = p.parse_args(argv)
    keys, rng = DeviceKeys(a.device_id), random.Random(a.seed + 1)
    live = {"boot": "", "t": 0.0}

    def on_hb(sample: zenoh.Sample) -> None:  # our own garbage loops back here too
        try:
            d = msgspec.msgpack.decode(sample.payload.to_bytes())
            boot, t = d["boot"], float(d["t"])
        except (msgspec.DecodeError, KeyError, TypeError, ValueError):
            return
        if isinstance(boot, str) and not boot.startswith("forged"):
            live["boot"], live["t"] = boot, t

    sent = {"messages": 0, "bytes": 0, "forged_live_plans": 0, "forged_live_heartbeats": 0,
            "other_boot_plans": 0}
    roles = tuple(r for r in a.roles.split(",") if r)
    sessions = _role_sessions(a.connect, a.tls_dir, roles)
    try:
        watch = next(iter(sessions.values()))
        sub = watch.declare_subscriber(keys.heartbeat("planner"), on_hb)
        msgs = [(o, k, m) for k, m in pool(a.device_id, a.seed)
                if (o := owner(a.device_id, k, sessions)) is not None]  # fmt: skip
        plans = owner(a.device_id, keys.plan, sessions)
        if plans is None:
            raise SystemExit("the flood needs the planner role (forged plans)")
        end = time.monotonic() + a.duration
        i = 0
        while time.monotonic() < end:
            sess, key, payload = msgs[i % len(msgs)]
            if i % 50 == 0 and live["boot"]:  # forged plans from the live planner's boot
                far = rng.random() < 0.5  # the CoM 2 m away, or dt = 1e9
                payload = _plan(a.device_id, live["boot"], live["t"], rng.randrange(2**40),
                                2.0 if far else 0.0, 0.02 if far else 1e9)  # fmt: skip
                sess, key = plans, keys.plan
                sent["forged_live_plans"] += 1
            elif i % 50 == 10 and live["boot"]:  # the live planner's boot, failing its QP
                payload = CODEC.dumps(s.HeartbeatWire(
                    v=1, device=a.device_id, node="planner", boot=live["boot"], seq=i,
                    wall=time.time(), t=live["t"], mode="planning", faults=64))  # fmt: skip
                sess, key = plans, keys.heartbeat("planner")
                sent["forged_live_heartbeats"] += 1
            elif i % 50 == 25:  # a plausible plan, now, from another (random) planner boot
                payload = _plan(a.device_id, f"forged{rng.randrange(10**6)}", live["t"],
                                rng.randrange(2**40), 0.0, 0.02)  # fmt: skip
                sess, key = plans, keys.plan
                sent["other_boot_plans"] += 1
            sess.put(key, payload)
            sent["messages"] += 1
            sent["bytes"] += len(payload)
            i += 1
        sub.undeclare()
    finally:
        for sess in sessions.values():
            sess.close()
    sent["rate_per_s"] = sent["messages"] / a.duration if a.duration > 0 else 0.0
    if a.report:
        with open(a.report, "w") as f:
            json.dump(sent, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
