"""``ddpc replay A.rrd B.rrd``: both runs in one recording, aligned on their walk starts."""

import json
import socket
import urllib.request

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from console.compare import write_comparison
from console.recorder import Recorder, RecorderConfig
from console.viewer import ViewerConfig, WebViewer
from core.errors import ConfigError
from core.types import ExoState
from ddpc.cli import main
from layouts.blueprints import layout_path


def _session(path, stand_s, step_len, steps=4):
    rec = Recorder(RecorderConfig(path, path.stem, user="anna"))
    states = []
    n_stand, per = round(stand_s * 1000), 500
    for k in range(n_stand + (steps + 1) * per):
        w = k - n_stand
        step = w // per if w >= 0 else 0  # the feet move on at each stance switch
        x = step_len * step
        states.append(ExoState(
            t=k * 1e-3, step_index=step, stance=step % 2, eta=np.full(6, 0.01 * (step % 2)),
            mu=np.zeros(4), foot_l=np.array([x, 0.1, 0]), foot_r=np.array([x, -0.1, 0]),
            mode="walking" if w >= 0 else "standing",
        ))  # fmt: skip
    for i in range(0, len(states), 40):
        rec.submit(states[i : i + 40], [], None)
    rec.close()
    return rec.summary()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    a, b = d / "run-a.rrd", d / "run-b.rrd"
    return a, b, _session(a, 0.2, 0.10), _session(b, 0.5, 0.15)


def _series(path, entity):
    t, v = [], []
    for c in RrdReader(path).stream():
        if c.entity_path.lstrip("/") != entity or c.is_static:
            continue
        b = c.to_record_batch()
        t.append(b.column("walk_time").cast(pa.int64()).to_numpy())
        v.append(np.concatenate(b.column("Scalars:scalars").to_pylist()))
    return np.concatenate(t), np.concatenate(v)


def test_runs_are_aligned_on_walk_start(runs, tmp_path):
    a, b, sa, sb = runs
    out, summaries = write_comparison([a, b], tmp_path / "c.rrd")
    assert [s.info.session for s in summaries] == ["run-a", "run-b"]
    assert sa.metrics.walk_start_s == pytest.approx(0.2) and sb.metrics.walk_start_s == 0.5
    for run, stand in (("A", 0.2), ("B", 0.5)):
        t, _ = _series(out, f"{run}/com")
        assert t.min() == -round(stand * 1e9)  # the stand before the walk is before zero
        assert 0 in t  # the first walking row sits at walk_time 0
    for run, length in (("A", 0.10), ("B", 0.15)):
        t, steps = _series(out, f"{run}/step_length")
        np.testing.assert_allclose(steps, length, atol=1e-9)
        assert len(steps) == 4 and t.min() >= 0


def test_comparison_replay_opens_both_recordings_in_the_viewer(runs, tmp_path, capsys):
    a, b, _, _ = runs
    out = tmp_path / "kept.rrd"
    assert main(["replay", str(a), str(b), "--no-viewer", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert json.loads(text.splitlines()[0])[1]["steps"] == 4
    assert "runs A, B aligned on walk start" in text and out.is_file()

    def free():
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    cfg = ViewerConfig(grpc_port=free(), web_port=free())
    with WebViewer([out, layout_path("compare")], cfg) as viewer:
        with urllib.request.urlopen(f"http://127.0.0.1:{cfg.web_port}/", timeout=10) as r:
            assert r.status == 200
        assert viewer.proc.poll() is None


def test_compare_needs_two_to_six_runs(runs, tmp_path):
    a, _, _, _ = runs
    with pytest.raises(ConfigError, match="compare 2 to 6"):
        write_comparison([a], tmp_path / "x.rrd")
    assert main(["replay", str(a), "--out", str(tmp_path / "y.rrd")]) == 2
