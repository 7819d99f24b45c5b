"""Operator commands on the device node: what each one does and when it is refused.

Commands arrive on the node's Zenoh threads, wait in :class:`bridge.exo_intake.CommandIntake`
and run here on the control loop's thread between ticks (the E-STOP/stop lane first); every
one is acknowledged (ok, or refused with the reason). Refusals are
:class:`core.errors.DdpcError` subclasses whose message tells the operator what to do; any
other exception of a backend is caught too, logged and acknowledged as refused: a command
never raises into the control loop.

What the wire may ask is bounded here: profiles are names from the device's own list (never a
path), pushes are limited in force, duration, concurrency and mode (:class:`PushLimits`).
"""

from __future__ import annotations

import logging
import re
import time
from typing import TYPE_CHECKING

from bridge import schema as s
from bridge.staleness import BLOCKING_FAULTS
from core.errors import BridgeError, ConfigError, DdpcError, FaultError
from core.types import Fault

if TYPE_CHECKING:
    from bridge.exo_node import ExoNode

log = logging.getLogger("bridge.exo_commands")
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def execute(node: ExoNode, cmd: s.CommandWire, pub: str = "ack") -> tuple[bool, str]:
    """Runs one command on ``node``, publishes its acknowledgement on ``pub``; returns it."""
    node.counters.inc(f"cmd_{cmd.kind}")
    try:
        ok, message = True, dispatch(node, cmd)
    except DdpcError as exc:
        ok, message = False, exc.message
    except Exception as exc:  # a backend bug must not end the control loop
        node.counters.inc("cmd_errors")
        log.exception("command %s failed", cmd.kind)
        ok, message = False, f"{cmd.kind} failed on the device: {type(exc).__name__}: {exc}"
    node.io.ack(cmd.id, ok, message[:500], pub)
    return ok, message


def run_lane(node: ExoNode, estop: s.CommandWire | None, stops: list[s.CommandWire]) -> None:
    """Runs the lane: the e-stop once (it was acknowledged on arrival), then the waiting stops
    once, every stop acknowledged with that outcome (superseded by an e-stop that ran)."""
    if estop is not None:
        node.counters.inc("cmd_estop")
        try:
            dispatch(node, estop)
        except Exception:  # ESTOP stays latched whatever the backend says
            node.counters.inc("cmd_errors")
            log.exception("the backend failed its e-stop (ESTOP stays latched)")
    if not stops:
        return
    if estop is not None:
        outcome = (True, "stop: superseded by estop")
        for c in stops:
            node.counters.inc("cmd_stop")
            node.io.ack(c.id, *outcome, "ack_lane")
        return
    first, *rest = stops
    ok, msg = execute(node, first, "ack_lane")
    for c in rest:
        node.counters.inc("cmd_stop")
        node.io.ack(c.id, ok, msg[:500], "ack_lane")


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
            node.gate.forget(node.t_now)
        node.backend.command(kind)
        return kind
    if kind == "reset":
        return _reset(node)
    if kind == "push":
        return _push(node, cmd)
    if kind == "profile":
        return _profile(node, cmd)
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
    if mode in ("walking", "stopping", "estop"):  # estop: the E-STOP's stop is still running
        raise FaultError(f"reset refused while {mode}: stop, wait for standing, reset")
    node.backend.command("reset")
    node.clear_node_faults()
    node.planner.clear()
    node.gate.forget(node.t_now)
    node.armed = False
    return "faults cleared"


def _push(node: ExoNode, cmd: s.CommandWire) -> str:
    lim = node.config.push
    mode = node.state.mode if node.state is not None else "idle"
    if mode not in lim.modes:
        raise FaultError(f"push refused while {mode}: pushes are allowed while "
                         f"{' or '.join(lim.modes)}")  # fmt: skip
    if node.faults & Fault.ESTOP:  # it stands after an E-STOP: no test disturbance on it
        raise FaultError("push refused while the E-STOP is latched: reset first")
    if not 0.0 < cmd.value <= lim.max_force:
        raise ConfigError(f"push force {cmd.value:g} N outside (0, {lim.max_force:g}] N")
    if not 0.0 < cmd.duration <= lim.max_duration:
        raise ConfigError(f"push duration {cmd.duration:g} s outside (0, {lim.max_duration:g}] s")
    now, active = node.t_now, node.wire_pushes
    while active and active[0][0] <= now:
        active.popleft()
    acting = sum(f for _, f in active)
    if len(active) >= lim.max_active or acting + cmd.value > lim.max_force:
        raise FaultError(
            f"{len(active)} pushes ({acting:g} N) still act: at most {lim.max_active} at once "
            f"and {lim.max_force:g} N in all; wait until they end"
        )
    node.backend.command("push", force=cmd.value, duration=cmd.duration, direction=cmd.direction)
    active.append((now + cmd.duration, cmd.value))
    return f"push {cmd.value:g} N for {cmd.duration:g} s applied"


def _profile(node: ExoNode, cmd: s.CommandWire) -> str:
    name = cmd.profile
    known = node.profiles()
    if not _NAME.match(name) or name not in known:
        shown = name if _NAME.match(name) else "(not a profile name)"
        raise ConfigError(f"unknown profile {shown}; this device has {known}")
    node.backend.command("profile", name=name, payload=cmd.value)
    extra = f" with a {cmd.value:g} kg payload" if cmd.value else ""
    return f"profile {name}{extra}"
