"""Chromium drives the Session tab (notes, bookmarks, live summary, presets) and the
clinician's page next to the engineer's; each effect is checked on the backend and in the
recording."""

from __future__ import annotations

import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.clinician import ClinicianApp, ClinicianConfig
from console.fake_backend import FakeBackend
from console.recorder import Recorder, RecorderConfig
from console.replay import summarize
from console.session import ConsoleSession
from store.presets import PresetStore
from tests.bench.stack_load import lighten
from tests.browser.flow import field, open_tab
from tests.browser.harness import browser_page, browser_pages, shot, wait_for

pytestmark = pytest.mark.browser


@pytest.fixture
def console(tmp_path):
    be = FakeBackend(speed=8.0, data_dir=tmp_path / "fake")
    rec = Recorder(RecorderConfig(tmp_path / "s.rrd", "browser-session", user="anna"))
    session = ConsoleSession(be, rec)
    app = ConsoleApp(session, ConsoleConfig(port=18720, view_hz=20.0, panel_hz=2.0,
                                            data_dir=tmp_path))  # fmt: skip
    clin = ClinicianApp(session, ClinicianConfig(port=18730))
    yield be, rec, app, clin, tmp_path
    clin.close()
    app.close()
    be.close()
    rec.close()


def _type(page, label: str, text: str) -> None:
    field(page, label).first.fill(text)  # Viser's text inputs lack a label association


def test_session_tab_notes_summary_and_presets(console):
    be, rec, app, _, data = console
    with browser_page(app.url) as page:
        page.get_by_role("button", name="E-STOP").wait_for()
        lighten(page)  # these checks need no 3D: the shared machine's cores go to the console
        open_tab(page, "Session")
        _type(page, "Note", "left knee discomfort")
        page.get_by_role("button", name="Add note").click()
        wait_for(lambda: [n.text for n in rec.summary().notes] == ["left knee discomfort"],
                 "the note in the recording")  # fmt: skip
        page.get_by_role("button", name="Mark").click()
        wait_for(lambda: [n.level for n in rec.summary().notes] == ["NOTE", "MARK"], "the mark")
        page.get_by_text("left knee discomfort").first.wait_for()
        page.get_by_text("steps").first.wait_for()  # the live summary
        # a preset of what runs now: the fake with its G accepted, ddpc, N = 25
        be.start_collect([0.1, 0.15])
        wait_for(lambda: not be.collect_progress().running and len(be.datasets()) == 2,
                 "the fake collection", 60.0)  # fmt: skip
        rep = be.fit_model([d.id for d in be.datasets()])
        be.accept_model(rep.id)
        be.set_controller("ddpc")
        page.get_by_role("button", name="Save preset").click()
        page.get_by_text("preset anna saved as revision 1").first.wait_for()
        saved = PresetStore(data).load("anna")
        assert saved.state.controller == "ddpc" and saved.state.g_sha256
        shot(page, "session-tab")
        # change what runs, then load the preset back: the diff first, applied on confirm
        be.set_controller("nominal")
        be.apply_profile("teen-150", 5.0)
        page.get_by_role("button", name="Load preset").click()
        page.get_by_text("changes:").first.wait_for()
        page.get_by_text("controller: nominal").first.wait_for()
        assert be.planner_status().controller == "nominal"  # nothing applied before confirm
        shot(page, "preset-diff")
        page.get_by_role("button", name="Confirm load").click()
        wait_for(lambda: be.planner_status().controller == "ddpc", "the preset's controller")
        assert be.active_profile().name == saved.state.profile
        assert be.active_profile().payload_kg == saved.state.payload_kg
        page.get_by_text("preset anna r1 loaded").first.wait_for()
    rec.close()
    live = rec.summary()
    again = summarize(data / "s.rrd")
    assert again == live and [n.level for n in again.notes] == ["NOTE", "MARK"]
    assert again.notes[0].t <= again.notes[1].t


def test_clinician_page_beside_the_engineer_page(console):
    be, rec, app, clin, _ = console
    with browser_pages([(clin.url, 900, 900), (app.url, 1280, 820)]) as (page, eng):
        page.get_by_role("button", name="E-STOP").wait_for()
        eng.get_by_role("button", name="E-STOP").wait_for()
        lighten(eng)  # two pages drawing software GL on the shared cores starve the browser
        lighten(page)
        for absent in ("Apply hyperparameters", "Rebuild G", "Run data collection"):
            assert page.get_by_role("button", name=absent).count() == 0
        page.get_by_label("Step length [m]", exact=True).fill("0.14")
        page.get_by_label("Step length [m]", exact=True).press("Enter")
        page.get_by_role("button", name="Start walking").click()
        wait_for(lambda: be.latest_state().mode == "walking", "walking from the clinician page")
        step0 = be.latest_state().step_index
        wait_for(lambda: be.latest_state().step_index >= step0 + 2, "two steps", 60.0)
        _type(page, "Note", "walks well")
        page.get_by_role("button", name="Add note").click()
        wait_for(lambda: any(n.text == "walks well" for n in rec.summary().notes), "the note")
        open_tab(eng, "Session")
        eng.get_by_text("walks well").first.wait_for()  # the engineer sees the clinician's note
        shot(page, "clinician-view")
        page.get_by_role("button", name="E-STOP").click()
        wait_for(lambda: be.latest_state().faults != 0, "the e-stop latched")
        page.get_by_text("Latched:").first.wait_for()
        page.get_by_role("button", name="Reset faults").click()
        wait_for(lambda: be.latest_state().faults == 0, "faults reset")
    s = rec.summary()
    assert s.metrics.estops == 1 and s.metrics.steps >= 2
