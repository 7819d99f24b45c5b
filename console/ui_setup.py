"""Panels for the session's setup: user profile, data collection and the model G."""

from __future__ import annotations

import threading
from typing import Any

import viser

from console.backend import DatasetInfo
from console.session import ActionResult, ConsoleSession, describe_model
from console.ui_common import MessageBox, on_click, set_md
from core.predictors import PREDICTORS


def _profile_md(info: Any) -> str:
    rows = "\n".join(f"| {k} | {v} |" for k, v in info.params.items())
    return f"| parameter | value |\n|---|---|\n{rows}"


class ProfilePanel:
    """Pick a profile, see its parameters, set a payload; applied after confirmation."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        be = session.backend
        active = be.active_profile()
        self.dropdown = gui.add_dropdown("Profile", be.profiles(), initial_value=active.name)
        self.params = gui.add_markdown(_profile_md(be.describe_profile(active.name)))
        self.payload = gui.add_number("Payload [kg]", active.payload_kg, step=1.0)
        self.apply = gui.add_button("Apply profile", icon=viser.Icon.USER_CHECK)
        self.active = gui.add_markdown(f"Active: **{active.name}**, payload {active.payload_kg} kg")
        self.msg = MessageBox(gui)

        @self.dropdown.on_update
        def _(_: viser.GuiEvent) -> None:
            try:
                self.params.content = _profile_md(be.describe_profile(self.dropdown.value))
            except Exception as exc:  # an unknown name from a stale tab: say so
                self.params.content = f"cannot describe profile: {exc}"

        on_click(self.apply, self._confirm)

    def _confirm(self, client: Any) -> None:
        name, payload = self.dropdown.value, float(self.payload.value)
        if client is None:  # programmatic click (tests): no dialog to confirm in
            self._apply(name, payload, None)
            return
        with client.gui.add_modal("Change the user profile?") as modal:
            client.gui.add_markdown(
                f"Apply **{name}** with a payload of **{payload:.1f} kg**? The device must be "
                "standing; the controller switches to the new model."
            )
            yes = client.gui.add_button("Confirm profile change", color="green")
            no = client.gui.add_button("Cancel")

            @yes.on_click
            def _(_: viser.GuiEvent) -> None:
                modal.close()
                self._apply(name, payload, client)

            @no.on_click
            def _(_: viser.GuiEvent) -> None:
                modal.close()

    def _apply(self, name: str, payload: float, client: Any) -> None:
        self.msg.note(f"_switching to {name}: the device rebuilds its model..._")
        result = self._s.apply_profile(name, payload)
        self.msg.show(result, client, self._s.fault_edges)
        p = self._s.backend.active_profile()
        self.active.content = f"Active: **{p.name}**, payload {p.payload_kg} kg"


WALKS = (0.10, 0.15, 0.0)
"""Step lengths of the collection walks offered at start [m] (0: no walk)."""


def datasets_md(items: list[DatasetInfo]) -> str:
    """The dataset table shown under the collection button."""
    if not items:
        return "_No datasets yet: run a collection._"
    rows = "\n".join(
        f"| {d.id} | {d.step_length:.2f} | {d.samples} | {d.dt:.3f} | {d.profile} | "
        f"{d.payload_kg:.0f} |"
        for d in items
    )
    return (
        "| dataset | step [m] | samples | dt [s] | profile | payload [kg] |\n"
        f"|---|---|---|---|---|---|\n{rows}"
    )


class DataPanel:
    """Runs the collection walks with progress, then lists the datasets."""

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        self.lengths = [
            gui.add_number(f"Walk {i + 1} step length [m]", v, step=0.01, min=0.0, max=0.2,
                           hint="one collection walk per step length; 0: no such walk")
            for i, v in enumerate(WALKS)
        ]  # fmt: skip
        self.run = gui.add_button("Run data collection", icon=viser.Icon.PLAYER_RECORD)
        self.progress = gui.add_progress_bar(0.0)
        self.status = gui.add_markdown("")
        self.table = gui.add_markdown(datasets_md(session.backend.datasets()))
        self.msg = MessageBox(gui)
        self._n_seen = -1
        on_click(self.run, self._run)

    def _run(self, client: Any) -> None:
        lengths = [float(h.value) for h in self.lengths if float(h.value) != 0.0]
        if not lengths:
            result = ActionResult(False, "set at least one walk's step length (0.05-0.20 m)")
        else:
            result = self._s.start_collect(lengths)
        self.msg.show(result, client, self._s.fault_edges)

    def refresh(self) -> None:
        """Updates progress and, when it changed, the dataset list."""
        p = self._s.backend.collect_progress()
        value = round(100.0 * p.fraction, 1)
        if self.progress.value != value:
            self.progress.value = value
        state = "running" if p.running else ("failed" if p.failed else "idle")
        set_md(self.status, f"{state}: {p.message}")
        items = self._s.backend.datasets()
        if len(items) != self._n_seen:
            self._n_seen = len(items)
            self.table.content = datasets_md(items)


class ModelPanel:
    """Rebuild G from chosen datasets, inspect it, accept it; pick earlier snapshots.

    The candidate shown is the backend's (a rebuild here, or a hyperparameter change that
    needs a new G): nothing runs it until *Accept G*.
    """

    def __init__(self, gui: viser.GuiApi, session: ConsoleSession) -> None:
        self._s = session
        self._gui = gui
        self.choose = gui.add_folder("Datasets to build G from")
        self.picks: dict[str, viser.GuiCheckboxHandle] = {}
        self.predictor = gui.add_dropdown("Predictor", PREDICTORS, initial_value="pinv")
        self.rebuild = gui.add_button("Rebuild G", icon=viser.Icon.REFRESH)
        self.report = gui.add_markdown("_No candidate G yet._")
        self.accept = gui.add_button("Accept G", icon=viser.Icon.CHECK, disabled=True)
        self.active = gui.add_markdown("")
        self.snapshots = gui.add_dropdown("G snapshots", ["(none)"])
        self.use = gui.add_button("Use selected snapshot")
        self.msg = MessageBox(gui)
        self._candidate = ""
        self._n_models = -1
        self._refresh_lock = threading.Lock()
        on_click(self.rebuild, self._rebuild)
        on_click(self.accept, lambda c: self._accept(self._candidate, c))
        on_click(self.use, lambda c: self._accept(self.snapshots.value.split(" ")[0], c))

    def _chosen(self) -> list[str]:
        return [ds for ds, box in self.picks.items() if box.value]

    def _sync_picks(self) -> None:
        """One checkbox per dataset (new ones ticked when they match the profile's payload)."""
        items = self._s.backend.datasets()
        if [d.id for d in items] == list(self.picks):
            return
        payload = self._s.backend.active_profile().payload_kg
        for ds in set(self.picks) - {d.id for d in items}:
            self.picks.pop(ds).remove()
        with self.choose:
            for d in items:
                if d.id not in self.picks:
                    label = f"{d.id} ({d.step_length:.2f} m, {d.payload_kg:.0f} kg)"
                    self.picks[d.id] = self._gui.add_checkbox(label, d.payload_kg == payload)

    def _rebuild(self, client: Any) -> None:
        self.msg.note("_fitting G..._")
        result = self._s.fit_model(self._chosen(), self.predictor.value)
        self.msg.show(result, client, self._s.fault_edges)
        self.refresh()

    def _accept(self, model_id: str, client: Any) -> None:
        self.msg.note(f"_swapping G {model_id} in: waiting for the planner..._")
        self.msg.show(self._s.accept_model(model_id), client, self._s.fault_edges)
        self._n_models = -1
        self.refresh()

    def refresh(self) -> None:
        """Shows the backend's candidate and the active G; updates the snapshot list."""
        with self._refresh_lock:  # the refresh thread and the buttons' callbacks
            self._refresh()

    def _refresh(self) -> None:
        be = self._s.backend
        self._sync_picks()
        cand = be.candidate()
        if cand is not None:
            self._candidate = cand.id
            text = "Candidate (not running until accepted): " + describe_model(cand)
            disabled = not cand.exciting
        else:
            self._candidate = ""
            text, disabled = "_No candidate G waiting._", True
        set_md(self.report, text)
        if self.accept.disabled != disabled:
            self.accept.disabled = disabled
        models = be.models()
        active = next((m for m in models if m.active), None)
        set_md(self.active, f"Accepted: {describe_model(active)}" if active else "")
        key = (tuple(m.id for m in models), active.id if active else "")
        if key == self._n_models or not models:
            return
        self._n_models = key
        self.snapshots.options = [f"{m.id}{' (active)' if m.active else ''}" for m in models]
