"""Per-user records: the session history (atomic appends) and versioned presets."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from core.errors import ConfigError, DataError
from store.history import SessionHistory
from store.presets import Change, PresetState, PresetStore, diff, sha256

ROOT = Path(__file__).resolve().parents[1]


def test_history_appends_one_line_per_session(tmp_path):
    h = SessionHistory(tmp_path)
    assert h.entries("anna") == [] and h.users() == []
    assert h.append("anna", {"session": "s1", "steps": 10})
    assert h.append("anna", {"session": "s2", "steps": 12})
    assert not h.append("anna", {"session": "s1", "steps": 99})  # idempotent by session id
    assert [e["steps"] for e in h.entries("anna")] == [10, 12]
    assert h.path("anna").read_text().count("\n") == 2
    assert h.users() == ["anna"] and h.sessions() == {"s1", "s2"}


def test_history_refuses_bad_names_and_reports_a_hand_broken_line(tmp_path):
    h = SessionHistory(tmp_path)
    for bad in ("../x", ".hidden", "a/b", "", "x" * 65):
        with pytest.raises(ConfigError, match="not allowed"):
            h.append(bad, {"session": "s"})
    with pytest.raises(DataError, match="session id"):
        h.append("anna", {"steps": 1})
    h.append("anna", {"session": "s1"})
    with open(h.path("anna"), "a") as f:
        f.write('{"session": "s2", "ste\n')
    with pytest.raises(DataError, match=r"sessions.jsonl:2 is not a JSON line"):
        h.entries("anna")


_APPENDER = """
import sys, time
from store.history import SessionHistory
h = SessionHistory(sys.argv[1])
for i in range(100000):
    h.append("anna", {"session": f"s{i}", "pad": "x" * 20_000})
"""


def test_history_survives_a_killed_writer(tmp_path):
    """SIGKILL at random instants of a process appending as fast as it can: the history is
    always whole lines of valid JSON (the atomic rename), and appends go on after."""
    h = SessionHistory(tmp_path)
    seen = 0
    for delay in (0.2, 0.5):
        p = subprocess.Popen([sys.executable, "-c", _APPENDER, str(tmp_path)], cwd=ROOT,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
        time.sleep(delay)
        while not h.path("anna").is_file() or len(h.entries("anna")) <= seen:
            time.sleep(0.05)  # at least one more append landed
        p.send_signal(signal.SIGKILL)
        p.wait()
        entries = h.entries("anna")  # raises on a torn line
        assert len(entries) > seen
        assert all(e["pad"] == "x" * 20_000 for e in entries)
        assert len({e["session"] for e in entries}) == len(entries)
        seen = len(entries)


def _state(**kw):
    base = dict(profile="user163_52kg", payload_kg=14.0, controller="ddpc",
                hyper={"T": 400, "N": 20, "Q": (1.0, 2.0)}, g_source="G003")  # fmt: skip
    return PresetState(**{**base, **kw})


def test_preset_round_trip_revisions_and_content_addressed_g(tmp_path):
    g = tmp_path / "G003.npz"
    g.write_bytes(b"not really a G, but bytes with a hash")
    store = PresetStore(tmp_path / "data")
    p1 = store.save("anna", _state(), g)
    assert p1.revision == 1 and p1.state.g_sha256 == sha256(g)
    assert p1.g_path == store.g_path(sha256(g)) and p1.g_path.read_bytes() == g.read_bytes()
    back = store.load("anna")
    assert back.state == p1.state and back.g_path == p1.g_path
    assert back.state.hyper["Q"] == (1.0, 2.0)
    p2 = store.save("anna", _state(payload_kg=20.0), g)
    assert p2.revision == 2 and store.load("anna").state.payload_kg == 20.0
    old = tmp_path / "data" / "presets" / "revisions" / "anna.r0001.toml"
    assert "payload_kg = 14.0" in old.read_text()
    g.unlink()  # the preset keeps its own copy
    assert store.load("anna").g_path.is_file() and store.names() == ["anna"]


def test_preset_refuses_a_changed_or_missing_g_and_other_formats(tmp_path):
    g = tmp_path / "G.npz"
    g.write_bytes(b"G bytes")
    store = PresetStore(tmp_path)
    p = store.save("ben", _state(), g)
    p.g_path.write_bytes(b"G bytes, edited")
    with pytest.raises(DataError, match="was changed after preset 'ben'"):
        store.load("ben")
    p.g_path.unlink()
    with pytest.raises(DataError, match="is missing"):
        store.load("ben")
    with pytest.raises(DataError, match=r"no preset 'carl'.*presets: ben"):
        store.load("carl")
    path = store.path("ben")
    path.write_text(path.read_text().replace("format = 1", "format = 7"))
    with pytest.raises(DataError, match="format 7"):
        store.load("ben")
    with pytest.raises(ConfigError, match="needs its file"):
        store.save("ben", _state(g_sha256="ab" * 32))
    with pytest.raises(ConfigError, match="not allowed"):
        store.save("../etc", _state())


def test_diff_lists_what_loading_would_change_in_apply_order():
    now = PresetState("default", 0.0, "nominal", {"T": 400, "N": 25, "Q": (1.0, 1.0)})
    pre = _state(g_sha256="ab" * 32)
    assert diff(now, pre) == [
        Change("profile", "default", "user163_52kg"),
        Change("payload [kg]", "0", "14"),
        Change("N", "25", "20"),
        Change("Q", "1, 1", "1, 2"),
        Change("G", "none", f"G003 ({'ab' * 6})"),
        Change("controller", "nominal", "ddpc"),
    ]
    assert diff(pre, pre) == []
    json.dumps([c.__dict__ for c in diff(now, pre)])  # shown in the page as plain text


def test_a_failed_append_changes_nothing(tmp_path, monkeypatch):
    """The rename is the commit: a crash before it leaves the history as it was."""
    h = SessionHistory(tmp_path)
    h.append("anna", {"session": "s1"})
    before = h.path("anna").read_bytes()

    def boom(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        h.append("anna", {"session": "s2"})
    monkeypatch.undo()
    assert h.path("anna").read_bytes() == before
    assert sorted(p.name for p in h.path("anna").parent.iterdir()) == [".lock", "sessions.jsonl"]
