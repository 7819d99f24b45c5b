"""``ddpc console --fake``: serves on loopback, records a session that replays."""

from console.replay import recompute_metrics
from ddpc.cli import main


def test_console_command_records_a_session(tmp_path, capsys):
    rc = main(["console", "--fake", "--data", str(tmp_path), "--port", "18660",
               "--duration", "1.5", "--speed", "2", "--slow-exit"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "console: http://127.0.0.1:" in out
    rrd = next((tmp_path / "sessions").glob("session-*.rrd"))
    assert f"recording: {rrd}" in out
    m = recompute_metrics(rrd)
    assert m.rows > 50 and m.steps == 0  # the fake device stood the whole time
    assert f"'rows': {m.rows}," in out  # the live metrics printed at exit match
    assert f"'uptime_s': {m.uptime_s!r}," in out
