"""The *Session* tab: the live summary, notes and bookmarks, the user's presets and trends.

Also the pieces the clinician's page reuses (:class:`NotesBox`, :func:`summary_md`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import viser
import viser.uplot as up

from console import presets as cp
from console.session import ActionResult, ConsoleSession
from console.summary import SessionSummary
from console.trends import trends
from console.ui_common import MessageBox, on_click, set_md
from core.errors import DdpcError
from store.history import SessionHistory
from store.presets import PresetStore

LISTS_EVERY_S = 2.0
"""Refresh period of what the tab reads from the data folder (presets, history) [s]."""


def summary_md(s: SessionSummary | None, short: bool = False) -> str:
    """The live summary as Markdown (``short``: the clinician's few lines)."""
    if s is None:
        return "_no recording: no session summary_"
    m = s.metrics

    def mm(x: float | None) -> str:
        return "-" if x is None or not np.isfinite(x) else f"{x * 1e3:.1f} mm"

    lines = [
        f"**steps** {m.steps} | **walking** {m.walking_s / 60:.1f} min | **up-time** "
        f"{m.uptime_s / 60:.1f} min",
        f"**distance** {m.distance_m:.2f} m | **mean speed** {m.mean_speed_mps:.3f} m/s",
        f"**falls** {m.falls} | **e-stops** {m.estops}",
    ]
    if not short:
        faults = ", ".join(f"{k} {v}" for k, v in m.faults.items() if v) or "none"
        lines += [
            f"**faults raised** {faults}",
            f"**stance CoP offset** x {mm(m.cop_offset_x_m)}, y {mm(m.cop_offset_y_m)} | "
            f"**tracking error** {m.tracking_error:.3g} m²s",
            f"**controllers** {s.controllers_text()} | **user** {s.info.user or '-'}",
        ]
    return "\n\n".join(lines)


class NotesBox:
    """A note field, *Add note* and *Mark* (a bookmark at the current time); both go into
    the recording as annotations (the Rerun timeline shows them) and into the summary."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        self.text = gui.add_text("Note", "", hint="what happened, e.g. 'left knee pain'")
        self.add = gui.add_button("Add note", icon=viser.Icon.NOTE)
        self.mark = gui.add_button("Mark", icon=viser.Icon.BOOKMARK)
        self.msg = MessageBox(gui)
        self.list = gui.add_markdown("")
        on_click(self.add, lambda c: self._note("NOTE", c))
        on_click(self.mark, lambda c: self._note("MARK", c))

    def _note(self, level: str, client: Any) -> None:
        rec = self._s.recorder
        text = self.text.value
        if rec is None:
            result = ActionResult(False, "nothing is recorded in this console: no notes")
        else:
            try:
                rec.note(text, level)
            except DdpcError as exc:
                result = ActionResult(False, exc.message)
            else:
                what = "bookmark" if level == "MARK" else "note"
                result = ActionResult(True, f"{what} added at the current time"
                                      + (f": {text.strip()}" if text.strip() else ""))  # fmt: skip
                self.text.value = ""
        self.msg.show(result, client)

    def refresh(self, summary: SessionSummary | None) -> None:
        notes = summary.notes[-8:] if summary is not None else ()
        set_md(self.list, "\n".join(f"- t={n.t:.1f} s **{n.level}** {n.text}" for n in notes))


class SessionPanel:
    """The Session tab of the engineer's page."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession, data_dir: Path) -> None:
        self._s = session
        self.store = PresetStore(data_dir)
        self.history = SessionHistory(data_dir)
        self.summary = gui.add_markdown(summary_md(None))
        with gui.add_folder("Notes and bookmarks"):
            self.notes = NotesBox(gui, session)
        with gui.add_folder("Presets"):
            rec = session.recorder
            user = rec.info.user if rec is not None else ""
            self.name = gui.add_text("Preset (user)", user, hint="the user's name")
            self.save = gui.add_button("Save preset", icon=viser.Icon.DEVICE_FLOPPY)
            self.load = gui.add_button("Load preset", icon=viser.Icon.FOLDER_OPEN)
            self.diff = gui.add_markdown("")
            self.confirm = gui.add_button("Confirm load", color="green", visible=False)
            self.cancel = gui.add_button("Cancel load", visible=False)
            self.msg = MessageBox(gui)
            self.known = gui.add_markdown("")
        with gui.add_folder("Trends of this user", expand_by_default=False):
            self.trend_md = gui.add_markdown("")
            self.plots = [self._plot(gui, t) for t in ("steps [-]", "walking time [min]",
                                                       "mean speed [m/s]",
                                                       "stance CoP offset x [mm]")]  # fmt: skip
        self._plan: cp.LoadPlan | None = None
        self._trend_key: tuple = ()
        self._files_at = -LISTS_EVERY_S
        on_click(self.save, self._save)
        on_click(self.load, self._ask)
        on_click(self.confirm, self._apply)
        on_click(self.cancel, lambda c: self._pending(None))

    @staticmethod
    def _plot(gui: viser.GuiApi, label: str) -> viser.GuiUplotHandle:
        return gui.add_uplot(
            data=(np.zeros(1), np.zeros(1)), title=label, aspect=2.5,
            series=(up.Series(label="session"), up.Series(label=label, stroke="#2b6cd9",
                                                          width=1.5)),
            scales={"x": up.Scale(time=False, auto=True)},
        )  # fmt: skip

    def _pending(self, plan: cp.LoadPlan | None) -> None:
        self._plan = plan
        self.confirm.visible = self.cancel.visible = plan is not None and bool(plan.changes)
        set_md(self.diff, "" if plan is None else plan.text())

    def _save(self, client: Any) -> None:
        name = self.name.value.strip()
        try:
            p = cp.save_current(self.store, name, self._s.backend)
        except DdpcError as exc:
            self.msg.show(ActionResult(False, exc.message), client)
            return
        g = f", G {p.state.g_source}" if p.state.g_sha256 else ", no G"
        text = f"preset {name} saved as revision {p.revision} ({p.state.profile}, " \
            f"{p.state.controller}{g})"  # fmt: skip
        self.msg.show(ActionResult(True, text), client)

    def _ask(self, client: Any) -> None:
        name = self.name.value.strip()
        try:
            plan = cp.plan_load(self.store, name, self._s.backend)
        except DdpcError as exc:
            self._pending(None)
            self.msg.show(ActionResult(False, exc.message), client)
            return
        self._pending(plan)
        if not plan.changes:
            self.msg.show(ActionResult(True, f"preset {name} matches what runs"), client)

    def _apply(self, client: Any) -> None:
        plan = self._plan
        if plan is None:
            return
        self._pending(None)
        self.msg.note(f"_loading preset {plan.preset.name}..._")
        results = cp.apply(self._s, plan)
        bad = [r for r in results if not r.ok]
        if bad:
            done = len(results) - 1
            self.msg.show(ActionResult(False, f"preset {plan.preset.name} stopped after "
                                       f"{done} step(s): {bad[0].message}"), client)  # fmt: skip
            return
        rec = self._s.recorder
        if rec is not None:
            rec.set_user(plan.preset.name)
        self.msg.show(ActionResult(True, f"preset {plan.preset.name} r{plan.preset.revision} "
                                   f"loaded ({len(results)} change(s))"), client)  # fmt: skip

    def refresh(self) -> None:
        """Live summary and notes; the known presets and the trends when they change."""
        rec = self._s.recorder
        summary = rec.summary() if rec is not None else None
        set_md(self.summary, summary_md(summary))
        self.notes.refresh(summary)
        self.notes.msg.expire(self._s.fault_edges)
        self.msg.expire(self._s.fault_edges)
        now = time.monotonic()
        if now - self._files_at < LISTS_EVERY_S:  # the rest reads the data folder
            return
        self._files_at = now
        names = self.store.names()
        set_md(self.known, "Presets: " + (", ".join(names) if names else "none yet"))
        self._trends(summary.info.user if summary is not None else "")

    def _trends(self, user: str) -> None:
        try:
            entries = self.history.entries(user) if user else []
        except DdpcError as exc:
            set_md(self.trend_md, f"**history unreadable**: {exc.message}")
            return
        key = (user, len(entries))
        if key == self._trend_key:
            return
        self._trend_key = key
        if not entries:
            set_md(self.trend_md, f"_no finished session of {user or 'this user'} yet_")
            return
        t = trends(entries)
        set_md(self.trend_md, f"{len(entries)} session(s) of **{user}**, oldest first")
        x = np.arange(1, len(entries) + 1, dtype=float)
        for plot, label in zip(self.plots, list(t.series)[:4], strict=True):
            plot.data = (x, t.series[label])
