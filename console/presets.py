"""Presets in the console: what runs now as a :class:`~store.presets.PresetState`, saving it
for a user, and loading one back through the operator actions (each validated and logged).

Loading goes in the order the backend needs: the profile and payload first (a profile change
drops the G of another user), then the preset's G (imported from its content-addressed file
and accepted: this sets T, T_ini and N), then the other hyperparameters, then the controller.
Each step is a :class:`~console.session.ConsoleSession` action; the first refused one stops
the load and says why (what was applied before it stays, and is listed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from console.backend import Backend
from console.session import ActionResult, ConsoleSession
from store.presets import Change, Preset, PresetState, PresetStore, diff, sha256

G_HYPER = ("T", "T_ini", "N")
"""Hyperparameters a G snapshot fixes (accepting it sets them)."""


def accepted_g(be: Backend) -> str:
    """The accepted G snapshot's id ("" for none): the planner reports a G in force only while
    DDPC runs, but a user's preset keeps the G accepted for them."""
    return next((m.id for m in be.models() if m.active), "")


def current_state(be: Backend) -> PresetState:
    """What the console runs now, in a preset's terms."""
    prof = be.active_profile()
    status = be.planner_status()
    g_id = accepted_g(be)
    g_file = be.model_file(g_id) if g_id else None
    return PresetState(
        profile=prof.name, payload_kg=float(prof.payload_kg), controller=status.controller,
        hyper=dict(be.hyper()), g_sha256=sha256(g_file) if g_file is not None else "",
        g_source=g_id,
    )  # fmt: skip


def save_current(store: PresetStore, name: str, be: Backend) -> Preset:
    """Saves what runs now as a new revision of ``name``'s preset."""
    state = current_state(be)
    g_file = be.model_file(state.g_source) if state.g_source else None
    return store.save(name, state, g_file)


@dataclass(frozen=True)
class LoadPlan:
    """A preset and what loading it would change (shown before it is applied)."""

    preset: Preset
    """The preset."""
    changes: tuple[Change, ...]
    """What differs from the running state, in apply order (empty: nothing to do)."""

    def text(self) -> str:
        """The changes as Markdown lines for the page (and the CLI)."""
        if not self.changes:
            return f"Preset **{self.preset.name}** r{self.preset.revision} matches what runs."
        head = (f"Loading preset **{self.preset.name}** r{self.preset.revision} "
                f"(saved {self.preset.saved}) changes:")  # fmt: skip
        return "\n".join([head, *(f"- {c.field}: {c.current} → **{c.preset}**"
                                  for c in self.changes)])  # fmt: skip


def plan_load(store: PresetStore, name: str, be: Backend) -> LoadPlan:
    """The preset ``name`` and its diff against what runs (DataError for a bad preset)."""
    p = store.load(name)
    return LoadPlan(p, tuple(diff(current_state(be), p.state)))


def apply(session: ConsoleSession, plan: LoadPlan) -> list[ActionResult]:
    """Applies a preset through the operator actions; stops at the first refusal."""
    be, want = session.backend, plan.preset.state
    fields = {c.field for c in plan.changes}
    out: list[ActionResult] = []

    def step(result: ActionResult) -> bool:
        out.append(result)
        return result.ok

    if fields & {"profile", "payload [kg]"} and not step(
        session.apply_profile(want.profile, want.payload_kg)
    ):
        return out
    if want.g_sha256 and plan.preset.g_path is not None:
        model_id = be.import_model(Path(plan.preset.g_path))
        if accepted_g(be) != model_id and not step(session.accept_model(model_id)):
            return out
    now = be.hyper()
    changes = {k: v for k, v in want.hyper.items()
               if k in now and now[k] != v and not (want.g_sha256 and k in G_HYPER)}  # fmt: skip
    if changes and not step(session.set_hyper(changes)):
        return out
    if be.planner_status().controller != want.controller:
        step(session.set_controller(want.controller))
    return out
