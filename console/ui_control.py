"""Panels for running the device: hyperparameters, controller, walking and status."""

from __future__ import annotations

from typing import Any

import viser

from console.backend import CONTROLLERS, HyperValue, PlannerStatus
from console.metrics import SessionMetrics
from console.session import ActionResult, ConsoleSession, fault_names
from console.ui_common import on_click, parse_floats, report, set_md
from core.errors import ConfigError
from core.types import ExoState

INT_FIELDS = ("T", "T_ini", "N")
"""Hyperparameters edited as integers (tuples, e.g. the Q and R diagonals, are edited as
comma-separated lists of the same length)."""


def parse_number(text: str, key: str, integer: bool) -> float | int:
    """Parses one field typed in the page; ConfigError names the field when malformed."""
    try:
        return int(text) if integer else float(text)
    except ValueError as exc:
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{key} must be {kind}, got {text!r}", field=key) from exc


class HyperPanel:
    """Live hyperparameters and controller; validated first, applied atomically."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        h = session.backend.hyper()
        self.fields: dict[str, viser.GuiTextHandle] = {}
        for key, value in h.items():
            text = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value}"
            self.fields[key] = gui.add_text(key, text, hint=f"hyperparameter {key}")
        self.apply = gui.add_button("Apply hyperparameters", icon=viser.Icon.ADJUSTMENTS)
        self.controller = gui.add_dropdown(
            "Controller", CONTROLLERS, initial_value=session.backend.planner_status().controller
        )
        self.current = gui.add_markdown("")
        self.msg = gui.add_markdown("")
        self._syncing = False
        on_click(self.apply, self._apply)

        @self.controller.on_update
        def _(event: viser.GuiEvent) -> None:
            if self._syncing:
                return
            report(self.msg, self._s.set_controller(self.controller.value), event.client)
            self.sync()

        self.sync()

    def changes(self) -> dict[str, HyperValue]:
        """Fields that differ from the backend's values, parsed (ConfigError when malformed)."""
        current = self._s.backend.hyper()
        out: dict[str, HyperValue] = {}
        for key, handle in self.fields.items():
            text = handle.value.strip()
            if isinstance(current[key], tuple):
                value: HyperValue = parse_floats(text, key, len(current[key]))
            elif isinstance(current[key], str):
                value = text
            else:
                value = parse_number(text, key, key in INT_FIELDS)
            if value != current[key]:
                out[key] = value
        return out

    def _apply(self, client: Any) -> None:
        try:
            changes = self.changes()
        except ConfigError as exc:
            result = ActionResult(False, exc.message)
            self._s.log.append(f"hyperparameter change refused: {exc.message}")
        else:
            if not changes:
                result = ActionResult(True, "no hyperparameter changed")
            else:
                result = self._s.set_hyper(changes)
        report(self.msg, result, client)
        self.sync(keep_fields=not result.ok)

    def sync(self, keep_fields: bool = False) -> None:
        """Shows the backend's values (fields too, unless a rejected edit is kept visible)."""
        h = self._s.backend.hyper()
        set_md(
            self.current,
            "Running: "
            + ", ".join(
                f"{k}={','.join(f'{x:g}' for x in v) if isinstance(v, tuple) else v}"
                for k, v in h.items()
            ),
        )
        if not keep_fields:
            for key, value in h.items():
                text = (
                    ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value}"
                )
                self.fields[key].value = text
        ctrl = self._s.backend.planner_status().controller
        if self.controller.value != ctrl:
            self._syncing = True
            try:
                self.controller.value = ctrl
            finally:
                self._syncing = False


class WalkPanel:
    """Start, stop, step length / duration (speed) and a push."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        self.step_length = gui.add_number("Step length [m]", 0.12, step=0.01)
        self.step_duration = gui.add_number("Step duration [s]", 1.0, step=0.05)
        self.speed = gui.add_markdown("")
        self.start = gui.add_button("Start walking", color="green", icon=viser.Icon.WALK)
        self.stop = gui.add_button("Stop walking", icon=viser.Icon.PLAYER_STOP)
        self.force = gui.add_number("Push force [N]", 40.0, step=5.0)
        self.push = gui.add_button("Push", icon=viser.Icon.HAND_STOP)
        self.msg = gui.add_markdown("")
        self._speed_text()

        @self.step_length.on_update
        def _(_: viser.GuiEvent) -> None:
            self._speed_text()

        @self.step_duration.on_update
        def _(_: viser.GuiEvent) -> None:
            self._speed_text()

        on_click(self.start, self._start)
        on_click(self.stop, lambda c: report(self.msg, self._s.stop_walk(), c))
        on_click(
            self.push,
            lambda c: report(self.msg, self._s.push(float(self.force.value), 0.2), c),
        )

    def _speed_text(self) -> None:
        d = float(self.step_duration.value)
        v = float(self.step_length.value) / d if d > 0 else float("nan")
        self.speed.content = f"Desired speed: **{v:.3f} m/s**"

    def _start(self, client: Any) -> None:
        length, dur = float(self.step_length.value), float(self.step_duration.value)
        report(self.msg, self._s.start_walk(length, dur), client)


def status_md(st: ExoState | None, ps: PlannerStatus, m: SessionMetrics | None) -> str:
    """The status block: mode, stance, faults, planner health, falls."""
    if st is None:
        return "_waiting for the device..._"
    faults = ", ".join(fault_names(st.faults)) or "none"
    lines = [
        f"**mode** {st.mode} | **stance** {'left' if st.stance == 0 else 'right'} | "
        f"**step** {st.step_index} | **t** {st.t:.2f} s",
        f"**faults (latched)** {faults}",
        f"**controller** {ps.controller} | **G** {ps.model_id or '-'} | "
        f"**QP** {ps.solve_ms:.2f} ms (max {ps.solve_ms_max:.2f}) | **plans** {ps.plans} | "
        f"**stale** {ps.stale} | **failed** {ps.failed} | "
        f"**planner** {'alive' if ps.alive else 'LOST'}",
    ]
    if m is not None:
        lines.append(
            f"**falls** {m.falls} | **e-stops** {m.estops} | **distance** {m.distance_m:.2f} m | "
            f"**tracking error** {m.tracking_error:.3g} m²s"
        )
    return "\n\n".join(lines)
