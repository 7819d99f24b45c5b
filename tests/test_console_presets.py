"""Presets through the console's operator actions (fake backend): what runs is saved with its G,
the diff is computed before anything applies, loading brings every field back (the G from its
content-addressed copy, under a new id when the console no longer has it), and the first
refused step stops the load."""

import time

import pytest

from console import presets as cp
from console.fake_backend import FakeBackend
from console.session import ConsoleSession
from store.presets import PresetStore, diff


def _wait(cond, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return False


@pytest.fixture
def session(tmp_path):
    be = FakeBackend(speed=10.0, data_dir=tmp_path / "fake")
    s = ConsoleSession(be)
    assert s.start_collect([0.1, 0.15]).ok
    assert _wait(lambda: not be.collect_progress().running and len(be.datasets()) == 2)
    rep = be.fit_model([d.id for d in be.datasets()])
    assert s.accept_model(rep.id).ok
    assert s.set_hyper({"R": (0.3, 0.3, 0.3, 0.3)}).ok
    assert s.set_controller("ddpc").ok
    yield s, PresetStore(tmp_path)
    be.close()


def test_save_then_load_brings_everything_back(session):
    s, store = session
    be = s.backend
    saved = cp.save_current(store, "anna", be)
    assert saved.revision == 1 and saved.state.controller == "ddpc"
    assert saved.state.g_sha256 and saved.g_path is not None and saved.g_path.is_file()
    assert saved.state.hyper["R"] == (0.3, 0.3, 0.3, 0.3)
    # another user's settings, another G (refitted: another snapshot, other bytes)
    assert s.set_controller("nominal").ok
    assert s.apply_profile("teen-150", 5.0).ok
    other = be.fit_model([d.id for d in be.datasets()])
    assert s.accept_model(other.id).ok and other.id != saved.state.g_source
    assert s.set_hyper({"R": (0.1, 0.1, 0.1, 0.1)}).ok
    plan = cp.plan_load(store, "anna", be)
    fields = [c.field for c in plan.changes]
    assert fields[:2] == ["profile", "payload [kg]"] and fields[-1] == "controller"
    assert "R" in fields and "G" in fields
    assert be.planner_status().controller == "nominal"  # planning a load applies nothing
    assert "- controller: nominal → **ddpc**" in plan.text()
    results = cp.apply(s, plan)
    assert all(r.ok for r in results), [r.message for r in results]
    now = cp.current_state(be)
    assert now.g_source == saved.state.g_source  # the preset's bytes are that snapshot's
    assert diff(now, saved.state) == []  # same profile, payload, hyper, G bytes, controller
    assert cp.plan_load(store, "anna", be).changes == ()


def test_a_refused_step_stops_the_load(session):
    s, store = session
    be = s.backend
    cp.save_current(store, "anna", be)
    assert s.set_controller("nominal").ok
    assert s.apply_profile("teen-150", 0.0).ok
    assert s.start_walk(0.12, 1.0).ok  # a profile change is refused while walking
    plan = cp.plan_load(store, "anna", be)
    results = cp.apply(s, plan)
    assert len(results) == 1 and not results[0].ok
    assert "only change while the device stands" in results[0].message
    assert be.active_profile().name == "teen-150" and be.planner_status().controller == "nominal"
