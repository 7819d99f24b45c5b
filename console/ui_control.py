"""Panels for running the device: hyperparameters, controller, walking and status."""

from __future__ import annotations

import math
from typing import Any

import viser

from console.backend import HyperValue, PlannerStatus, controllers
from console.metrics import SessionMetrics
from console.session import ActionResult, ConsoleSession, fault_names
from console.ui_common import MessageBox, on_click, set_md
from core.hyper_fields import FIELDS, Field
from core.types import ExoState

STEPS = {"samples": 1.0, "s": 0.001, "m": 0.001, "1/m²": 1.0}
"""Increment of the number fields by unit."""


def _fmt(v: HyperValue) -> str:
    if isinstance(v, tuple):
        return ", ".join(f"{x:g}" for x in v)
    return f"{v:g}" if isinstance(v, float) else str(v)


class HyperPanel:
    """Live hyperparameters and controller; validated first, applied atomically.

    Every field is a number input with its unit in the label (linked to the input). A vector
    (the Q and R diagonals, CoM bounds) has one field per entry; an entry that is infinite
    (no bound) is shown, not edited.
    """

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        h = session.backend.hyper()
        self.fields: dict[str, viser.GuiNumberHandle | tuple] = {}
        for f in FIELDS:
            if f.parts:
                with gui.add_folder(f"{f.key}: {f.doc} [{f.unit}]", expand_by_default=False):
                    self.fields[f.key] = tuple(
                        self._number(gui, f, i, x) for i, x in enumerate(h[f.key])
                    )
            else:
                self.fields[f.key] = self._number(gui, f, None, h[f.key])
        self.apply = gui.add_button("Apply hyperparameters", icon=viser.Icon.ADJUSTMENTS)
        # Before the planner's first report its controller reads "?": the page still builds
        # (a ValueError here broke the page of a browser that connected early) and sync()
        # shows the planner's choice once it reports.
        reported, names = session.backend.planner_status().controller, controllers()
        self.controller = gui.add_dropdown(
            "Controller", names, initial_value=reported if reported in names else names[0]
        )
        self.current = gui.add_markdown("")
        self.msg = MessageBox(gui)
        self._syncing = False
        on_click(self.apply, self._apply)

        @self.controller.on_update
        def _(event: viser.GuiEvent) -> None:
            if self._syncing:
                return
            self.msg.note(f"_switching to {self.controller.value}..._")
            result = self._s.set_controller(self.controller.value)
            self.msg.show(result, event.client, self._s.fault_edges)
            self.sync()

        self.sync()

    @staticmethod
    def _number(gui: viser.GuiApi, f: Field, i: int | None, value: float) -> Any:
        label = f.label if i is None else f.part_label(i)
        if not math.isfinite(float(value)):
            return gui.add_markdown(f"{label}: {value:g} (no bound; not edited here)")
        step = STEPS.get(f.unit, 0.001) if not f.integer else 1
        return gui.add_number(label, value, step=step, hint=f.doc)

    def _values(self) -> dict[str, HyperValue]:
        current = self._s.backend.hyper()
        out: dict[str, HyperValue] = {}
        for f in FIELDS:
            handle = self.fields[f.key]
            if isinstance(handle, tuple):
                out[f.key] = tuple(
                    float(h.value) if isinstance(h, viser.GuiNumberHandle) else float(c)
                    for h, c in zip(handle, current[f.key], strict=True)
                )
            elif f.integer:
                v = float(handle.value)
                out[f.key] = int(v) if v == int(v) else v  # 2.5 samples: refused by the check
            else:
                out[f.key] = float(handle.value)
        return out

    def changes(self) -> dict[str, HyperValue]:
        """Fields that differ from the backend's values."""
        current = self._s.backend.hyper()
        return {k: v for k, v in self._values().items() if v != current[k]}

    def _apply(self, client: Any) -> None:
        changes = self.changes()
        if not changes:
            result = ActionResult(True, "no hyperparameter changed")
        else:
            self.msg.note("_validating and applying..._")
            result = self._s.set_hyper(changes)
        self.msg.show(result, client, self._s.fault_edges)
        self.sync(keep_fields=not result.ok or not isinstance(result.value, dict))

    def sync(self, keep_fields: bool = False) -> None:
        """Shows what the planner reports in force (fields too, unless an edit is kept)."""
        h = self._s.backend.hyper()
        ps = self._s.backend.planner_status()
        set_md(self.current, in_force_md(ps, h))
        if not keep_fields:
            for f in FIELDS:
                handle = self.fields[f.key]
                handles = handle if isinstance(handle, tuple) else (handle,)
                values = h[f.key] if isinstance(h[f.key], tuple) else (h[f.key],)
                for hd, v in zip(handles, values, strict=True):
                    if isinstance(hd, viser.GuiNumberHandle) and hd.value != v:
                        hd.value = v
        if ps.controller in controllers() and self.controller.value != ps.controller:
            self._syncing = True
            try:
                self.controller.value = ps.controller
            finally:
                self._syncing = False


_DIGESTS: dict = {}


def in_force_md(ps: PlannerStatus, hyper: dict[str, HyperValue]) -> str:
    """What the planner itself reports running, and the last failure if any."""
    from core.hyper import Hyperparameters
    from core.hyper_fields import BY_KEY, apply_changes, hyper_digest

    f = ps.in_force
    if f is None:
        return "_waiting for the planner's report..._"
    key = tuple(hyper.items())
    if _DIGESTS.get("key") != key:  # validating a set costs ~1 ms: once per change
        _DIGESTS.update(key=key, digest=hyper_digest(apply_changes(Hyperparameters(), hyper)))
    asked = _DIGESTS["digest"]
    same = "= the list below" if f.digest == asked else "**differs from the list below**"
    text = (
        f"**In force** (the planner's report, configuration {f.seq} {f.state}): controller "
        f"**{f.controller}**, G {f.model_id or '-'}, hyperparameters #{f.digest} ({same})"
    )
    if f.state == "failed":
        text += f"\n\n**The last change FAILED**: {f.error}. The planner runs on as shown."
    text += "\n\n" + ", ".join(f"{BY_KEY[k].key}={_fmt(v)}" for k, v in hyper.items())
    return text


class WalkPanel:
    """Start, stop, step length / duration (speed) and a push."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        self.step_length = gui.add_number("Step length [m]", 0.12, step=0.01, min=0.05, max=0.2)
        self.step_duration = gui.add_number("Step duration [s]", 1.0, step=0.05)
        self.speed = gui.add_markdown("")
        self.start = gui.add_button("Start walking", color="green", icon=viser.Icon.WALK)
        self.stop = gui.add_button("Stop walking", icon=viser.Icon.PLAYER_STOP)
        self.force = gui.add_number("Push force [N]", 40.0, step=5.0, min=0.0, max=200.0)
        self.push_s = gui.add_number("Push duration [s]", 0.2, step=0.05, min=0.0, max=2.0)
        self.push = gui.add_button("Push", icon=viser.Icon.HAND_STOP)
        self.msg = MessageBox(gui)
        self._speed_text()

        @self.step_length.on_update
        def _(_: viser.GuiEvent) -> None:
            self._speed_text()

        @self.step_duration.on_update
        def _(_: viser.GuiEvent) -> None:
            self._speed_text()

        on_click(self.start, self._start)
        on_click(self.stop, lambda c: self._show(self._s.stop_walk(), c))
        on_click(
            self.push,
            lambda c: self._show(
                self._s.push(float(self.force.value), float(self.push_s.value)), c
            ),
        )

    def _show(self, result: ActionResult, client: Any) -> None:
        self.msg.show(result, client, self._s.fault_edges)

    def _speed_text(self) -> None:
        d = float(self.step_duration.value)
        v = float(self.step_length.value) / d if d > 0 else float("nan")
        self.speed.content = f"Desired speed: **{v:.3f} m/s**"

    def _start(self, client: Any) -> None:
        length, dur = float(self.step_length.value), float(self.step_duration.value)
        self.msg.note("_starting: waiting for the device to walk..._")
        self._show(self._s.start_walk(length, dur), client)


def status_md(
    st: ExoState | None, ps: PlannerStatus, m: SessionMetrics | None, busy: str = ""
) -> str:
    """The status block: mode, stance, faults, planner health, falls."""
    if st is None:
        return "_waiting for the device..._"
    faults = ", ".join(fault_names(st.faults)) or "none"
    lines = [
        f"**mode** {st.mode} | **stance** {'left' if st.stance == 0 else 'right'} | "
        f"**step** {st.step_index} | **t** {st.t:.2f} s"
        + (f" | **working on** {busy}..." if busy else ""),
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
