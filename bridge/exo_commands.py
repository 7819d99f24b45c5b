"""Operator commands on the device node: what each one does and when it is refused.

Commands arrive on the node's Zenoh thread, are queued and executed here on the control loop's
thread between ticks; every one is acknowledged (ok, or refused with the reason). Refusals are
:class:`core.errors.DdpcError` subclasses whose message tells the operator what to do.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from bridge import schema as s
from bridge.staleness import BLOCKING_FAULTS
from core.errors import BridgeError, DdpcError, FaultError
from core.types import Fault

if TYPE_CHECKING:
    from bridge.exo_node import ExoNode


def execute(node: ExoNode, cmd: s.CommandWire) -> None:
    """Runs one command on ``node`` and publishes its acknowledgement."""
    node.counters.inc(f"cmd_{cmd.kind}")
    try:
        message, ok = dispatch(node, cmd), True
    except DdpcError as exc:
        ok, message = False, exc.message
    node.io.ack(cmd.id, ok, message)


def dispatch(node: ExoNode, cmd: s.CommandWire) -> str:
    """Executes ``cmd``; returns the acknowledgement text or raises a DdpcError (refused)."""
    kind = cmd.kind
    if kind == "ping":
        return "pong"
    if kind == "start":
        return _start(node)
    if kind in ("stop", "estop"):
        node.armed = False
        if kind == "estop":
            node.latch(Fault.ESTOP)
            node.gate.forget()
        node.backend.command(kind)
        return kind
    if kind == "reset":
        return _reset(node)
    if kind == "push":
        node.backend.command(
            "push", force=cmd.value, duration=cmd.duration, direction=cmd.direction
        )
        return "push applied"
    if kind == "profile":
        node.backend.command("profile", name=cmd.profile)
        return f"profile {cmd.profile}"
    node.backend.command(kind, value=cmd.value)  # set_speed, set_step_length
    return f"{kind} {cmd.value:g}"


def _start(node: ExoNode) -> str:
    faults = node.faults
    if faults & BLOCKING_FAULTS:
        raise FaultError(f"faults 0x{faults:x} latched: send reset first", faults=faults)
    if not node.config.require_planner:
        node.backend.command("start")
        return "walking"
    if not node.planner.state(time.monotonic()).alive:
        raise BridgeError("no planner heartbeat: start the planner first")
    node.armed = True
    return "armed: walking starts with the first valid plan"


def _reset(node: ExoNode) -> str:
    mode = node.state.mode if node.state is not None else "idle"
    if mode in ("walking", "stopping"):
        raise FaultError(f"reset refused while {mode}: stop, wait for standing, reset")
    node.backend.command("reset")
    node.clear_node_faults()
    node.planner.clear()
    node.gate.forget()
    node.armed = False
    return "faults cleared"
