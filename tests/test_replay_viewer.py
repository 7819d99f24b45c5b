"""``ddpc replay``: the web viewer runs on loopback as a managed process; metrics print."""

import json
import socket
import urllib.request

import numpy as np
import pytest

from console.recorder import Recorder, RecorderConfig
from console.viewer import ViewerConfig, WebViewer
from core.errors import DataError
from core.types import ExoState
from ddpc.cli import main
from layouts.blueprints import layout_path


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "s.rrd"
    rec = Recorder(RecorderConfig(path, "viewer-test"))
    states = [ExoState(t=k * 0.01, foot_l=np.array([0.01 * k, 0.1, 0]),
                       foot_r=np.array([0.01 * k, -0.1, 0]), mode="walking", step_index=k // 10)
              for k in range(100)]  # fmt: skip
    rec.submit(states, [], None)
    rec.close()
    return path


def test_web_viewer_serves_on_loopback_and_stops(rrd):
    cfg = ViewerConfig(grpc_port=_free_port(), web_port=_free_port())
    with WebViewer([rrd, layout_path("replay")], cfg) as viewer:
        assert viewer.url.startswith(f"http://127.0.0.1:{cfg.web_port}/?url=rerun%2Bhttp")
        with urllib.request.urlopen(f"http://127.0.0.1:{cfg.web_port}/", timeout=10) as r:
            assert r.status == 200
        pid = viewer.proc.pid
    assert viewer.proc.poll() is not None, f"viewer {pid} still running"
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", cfg.web_port)) != 0


def test_viewer_refuses_missing_file(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        WebViewer([tmp_path / "missing.rrd"])


def test_replay_command_prints_recomputed_metrics(rrd, capsys):
    assert main(["replay", str(rrd), "--no-viewer"]) == 0
    out = json.loads(capsys.readouterr().out)
    # states 10 ms apart: every other one opens a 20 ms slot (steps change on the grid), and
    # the last state closes the session
    assert out["rows"] == 51 and out["walking_s"] == pytest.approx(0.99, abs=1e-12)
    assert out["steps"] == 9 and out["distance_m"] == pytest.approx(0.99, abs=1e-9)
