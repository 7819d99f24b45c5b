"""Every session reaches its user's history: at a normal exit, and after a killed console (the
next start recovers it from its recording); ``ddpc summary`` reads files and histories."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from console.replay import summarize
from core.errors import DataError
from ddpc.cli import main
from store.history import SessionHistory

ROOT = Path(__file__).resolve().parents[1]
USER = "adult-m-180"  # the fake backend's first profile: the session's user without a preset


def _wait(cond, what, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _recorded_s(rrd):
    """Session time in the file so far (what a reader finds up to its last whole message)."""
    try:
        return summarize(rrd).metrics.duration_s
    except DataError:
        return 0.0


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A console killed with SIGKILL after a few flushes of its recording."""
    data = tmp_path_factory.mktemp("data")
    log = data / "out.log"
    with open(log, "w") as out:
        p = subprocess.Popen(
            [sys.executable, "-m", "ddpc", "console", "--fake", "--data", str(data), "--port",
             "18680", "--speed", "8", "--duration", "300"],
            cwd=ROOT, stdout=out, stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )  # fmt: skip
        try:
            _wait(lambda: list((data / "sessions").glob("*.open")), "the session marker")
            rrd = next((data / "sessions").glob("*.rrd"))
            _wait(lambda: _recorded_s(rrd) > 6.0, "a few flushes of the recording")
        finally:
            p.send_signal(signal.SIGKILL)
            p.wait()
    return data, rrd


def test_a_killed_session_is_recovered_at_the_next_start(killed, capsys):
    data, rrd = killed
    hist = SessionHistory(data)
    assert hist.entries(USER) == []  # the killed console wrote no history line
    assert (data / "sessions" / f"{rrd.stem}.open").is_file()
    rc = main(["console", "--fake", "--data", str(data), "--port", "18690", "--duration", "1.5",
               "--speed", "2", "--slow-exit"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "recovered" in out and rrd.stem in out
    entries = hist.entries(USER)
    assert [e["recovered"] for e in entries] == [True, False]
    first = entries[0]
    assert first["session"] == rrd.stem and first["duration_s"] > 6.0
    assert first == {**summarize(rrd).as_dict(), "recording": f"sessions/{rrd.name}",
                     "recovered": True}  # fmt: skip
    assert not list((data / "sessions").glob("*.open"))  # both closed
    # a third start finds nothing to recover and appends its own line only
    assert main(["console", "--fake", "--data", str(data), "--port", "18695", "--duration",
                 "1.0", "--slow-exit"]) == 0  # fmt: skip
    assert "recovered" not in capsys.readouterr().out
    assert len(hist.entries(USER)) == 3


def test_summary_prints_files_side_by_side_and_user_histories(killed, capsys, tmp_path):
    data, rrd = killed
    others = sorted(p for p in (data / "sessions").glob("*.rrd") if p != rrd)
    files = [rrd, *others[:1]] if others else [rrd, rrd]
    assert main(["summary", *map(str, files)]) == 0
    table = capsys.readouterr().out
    assert table.splitlines()[0].split() == [f.stem for f in files]
    assert "up-time [s]" in table and "stance CoP offset x [mm]" in table
    assert main(["summary", str(rrd), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == summarize(rrd).as_dict()
    if not SessionHistory(data).entries(USER):  # run alone: the next start recovers it
        assert main(["console", "--fake", "--data", str(data), "--port", "18697",
                     "--duration", "1.0", "--slow-exit"]) == 0  # fmt: skip
        capsys.readouterr()
    assert SessionHistory(data).entries(USER)
    png = tmp_path / "t.png"
    assert main(["summary", "--user", USER, "--data", str(data), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert rrd.stem in out and f"trends: {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["summary", "--user", "nobody", "--data", str(data)]) == 2
    assert "no sessions of user 'nobody'" in capsys.readouterr().err
    assert main(["summary", "--png"]) == 2


def test_console_starts_with_a_users_preset(tmp_path, capsys):
    """``ddpc console --preset NAME``: prints what the preset changes, applies it, and the
    session (and its history line) belongs to that user."""
    from store.presets import PresetState, PresetStore

    hyper = {"N": 25, "R": (0.2, 0.2, 0.2, 0.2)}
    PresetStore(tmp_path).save("anna", PresetState("teen-150", 4.0, "nominal", hyper))
    rc = main(["console", "--fake", "--data", str(tmp_path), "--port", "18700", "--duration",
               "1.0", "--slow-exit", "--preset", "anna"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "Loading preset anna r1" in out and "- profile: adult-m-180 → teen-150" in out
    assert "- N: 20 → 25" in out and "preset: OK: profile teen-150 applied" in out
    assert "clinician: http://127.0.0.1:18701" in out
    entries = SessionHistory(tmp_path).entries("anna")
    assert len(entries) == 1 and entries[0]["user"] == "anna"
    assert main(["console", "--fake", "--data", str(tmp_path), "--port", "18705", "--duration",
                 "1.0", "--slow-exit", "--preset", "nobody"]) == 2  # fmt: skip
    assert "no preset 'nobody'" in capsys.readouterr().err


def test_a_session_started_in_the_same_second_gets_its_own_recording(tmp_path, monkeypatch):
    """Found by the killed-console test under load: the restarted console's id (whole
    seconds) equalled the killed one's, so it skipped that session's recovery and would have
    written over its recording."""
    import ddpc.cmd_console as cc

    monkeypatch.setattr(cc.time, "strftime", lambda fmt: "session-20261225-120000")
    assert cc._new_session(tmp_path) == ("session-20261225-120000",
                                         tmp_path / "session-20261225-120000.rrd")
    (tmp_path / "session-20261225-120000.open").write_text("{}")  # killed: marker only
    assert cc._new_session(tmp_path)[0] == "session-20261225-120000-2"
    (tmp_path / "session-20261225-120000-2.rrd").write_bytes(b"")
    assert cc._new_session(tmp_path)[0] == "session-20261225-120000-3"
