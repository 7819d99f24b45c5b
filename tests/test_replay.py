"""A session's .rrd read back in Python: streams exact, metrics equal to the live ones."""

import numpy as np
import pytest
import rerun as rr

from console.backend import PlannerStatus
from console.recorder import Recorder, RecorderConfig
from console.replay import read_session, recompute_metrics
from core.errors import ConfigError, DataError
from core.types import ExoState, Fault, PlanSegment
from layouts.blueprints import layout_path


def _states(rng, n, t0=0.0):
    out = []
    for k in range(n):
        t = t0 + k * 0.001
        out.append(
            ExoState(
                t=t,
                seq=k,
                stance=(k // 300) % 2,
                step_index=k // 300,
                eta=rng.normal(0, 0.1, 6),
                mu=rng.normal(0, 0.02, 4),
                com=np.array([0.1 * t, 0.0, 0.84]),
                foot_l=np.zeros(3),
                foot_r=np.zeros(3),
                q=rng.normal(0, 0.1, 12),
                mode="walking" if k > 50 else "standing",
                faults=Fault.ESTOP if k > 900 else 0,
            )
        )
    return out


def _plan(t, rng):
    return PlanSegment(t0=t, dt=0.02, eta=rng.normal(0, 0.1, (20, 6)), mu=np.zeros((20, 4)),
                       source="ddpc", stamp=t)  # fmt: skip


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    rng = np.random.default_rng(7)
    path = tmp_path_factory.mktemp("rec") / "s.rrd"
    rec = Recorder(RecorderConfig(path, "test-session"))
    states = _states(rng, 1000)
    status = PlannerStatus("ddpc", 1.5, 2.0, 10, 0, 0, "G001")
    for i in range(0, 1000, 40):  # batches as the console's poll loop drains them
        plans = [_plan(states[i].t, rng)]
        rec.submit(states[i : i + 40], plans, status)
        if i == 400:
            rec.event("G rebuilt: G001")
    live = rec.close()
    return path, states, live


def test_streams_round_trip_exactly(session):
    path, states, _ = session
    s = read_session(path)
    assert len(s.t) == 1000
    np.testing.assert_array_equal(s.eta, np.array([x.eta for x in states]))
    np.testing.assert_array_equal(s.mu, np.array([x.mu for x in states]))
    np.testing.assert_array_equal(s.step_index, [x.step_index for x in states])
    assert s.events == ("G rebuilt: G001",)
    assert np.isfinite(s.eta_ref).all()  # a plan covered every state


def test_recomputed_metrics_match_live(session):
    path, _, live = session
    again = recompute_metrics(path)
    assert again == live
    assert live.samples == 1000 and live.steps == 3 and live.estops == 1
    assert live.walking_s == pytest.approx(0.949, abs=1e-12)
    assert live.tracking_error > 0


def test_bad_files_are_rejected_clearly(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        read_session(tmp_path / "nope.rrd")
    with pytest.raises(DataError, match="No recording store"):
        read_session(layout_path("replay"))  # a blueprint file, not a recording
    other = tmp_path / "other.rrd"
    rec = rr.RecordingStream("someone-else", recording_id="x")
    rec.set_sinks(rr.FileSink(str(other)))
    rec.set_time("sim_time", duration=0.5)
    rec.log("foo", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    with pytest.raises(DataError, match="lacks the streams"):
        read_session(other)
    with pytest.raises(ConfigError, match=r"\.rrd"):
        Recorder(RecorderConfig(tmp_path / "x.txt", "x"))


def test_a_device_clock_restart_keeps_the_session_clock_monotonic(tmp_path):
    """A profile change restarts the simulator at t=0: time goes on, metrics still match."""
    path = tmp_path / "restart.rrd"
    rec = Recorder(RecorderConfig(path, "restart"))
    rng = np.random.default_rng(1)
    first = _states(rng, 500, t0=5.0)
    second = _states(rng, 500, t0=0.0)  # the new plant's clock
    rec.submit(first[:300], [], None)
    rec.submit(first[300:] + second[:200], [], None)  # the restart inside a batch
    rec.submit(second[200:], [], None)
    live = rec.close()
    s = read_session(path)
    assert np.all(np.diff(s.t) > 0) and len(s.t) == 1000
    assert s.t[500] == pytest.approx(s.t[499] + 0.001, abs=1e-12)
    assert any("device clock restarted" in e for e in s.events)
    assert recompute_metrics(path) == live
    assert live.duration_s == pytest.approx(0.999, abs=1e-9)
