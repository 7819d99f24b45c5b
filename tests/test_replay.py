"""A session's .rrd read back in one streaming pass: rows exact, summary equal to the live one,
and the metrics checked against a direct computation on the 1 kHz states."""

import numpy as np
import pytest
import rerun as rr

from console.backend import PlannerStatus
from console.lean import MODE_CODES, Reducer
from console.recorder import Recorder, RecorderConfig
from console.replay import read_session, recompute_metrics, summarize
from core.errors import ConfigError, DataError
from core.types import ExoState, Fault, PlanSegment
from layouts.blueprints import layout_path


def _states(rng, n, t0=0.0):
    out = []
    for k in range(n):
        t = t0 + k * 0.001
        x = 0.12 * (k // 300)  # the feet midpoint moves 0.12 m at every step
        out.append(ExoState(
            t=t, seq=k, stance=(k // 300) % 2, step_index=k // 300,
            eta=0.05 * np.sin(2 * np.pi * t + np.arange(6)) + rng.normal(0, 1e-3, 6),
            mu=rng.normal(0, 0.02, 4),
            com=np.array([0.1 * t, 0.0, 0.84]), foot_l=np.array([x, 0.1, 0.0]),
            foot_r=np.array([x, -0.1, 0.0]), q=rng.normal(0, 0.1, 12),
            mode="walking" if k > 50 else "standing", faults=Fault.ESTOP if k > 900 else 0,
        ))  # fmt: skip
    return out


def _plan(t, rng):
    return PlanSegment(t0=t, dt=0.02, eta=rng.normal(0, 1e-3, (20, 6)), mu=np.zeros((20, 4)),
                       source="ddpc", stamp=t)  # fmt: skip


def _record(path, states, rng, flush_s=5.0, notes=True):
    rec = Recorder(RecorderConfig(path, "test-session", user="anna", flush_s=flush_s))
    nominal = PlannerStatus("nominal", 0.0, 0.0, 0, 0, 0, "")
    ddpc = PlannerStatus("ddpc", 1.5, 2.0, 10, 0, 0, "G001")
    plans_sent = []
    for i in range(0, len(states), 40):  # batches as the console's poll loop drains them
        plans = [_plan(states[i].t, rng)]
        plans_sent += plans
        rec.submit(states[i : i + 40], plans, nominal if i < 400 else ddpc)
        if i == 400:
            rec.event("G accepted: G001")
            if notes:
                rec.note("feels the left knee", "NOTE")
                rec.note("", "MARK")
    rec.close()
    return rec.summary(), plans_sent


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    rng = np.random.default_rng(7)
    path = tmp_path_factory.mktemp("rec") / "s.rrd"
    states = _states(rng, 1000)
    live, plans = _record(path, states, rng)
    return path, states, live, plans


def test_rows_round_trip_exactly(session):
    path, states, _, plans = session
    s = read_session(path)
    red = Reducer()  # the same reduction, outside the recorder, plus the session's last sample
    lean, tail = red.reduce(states, plans, 0), red.finish()
    np.testing.assert_array_equal(s.rows.t_ns, np.r_[lean.rows.t_ns, tail.rows.t_ns])
    assert s.rows.t_ns[-1] == 999_000_000
    np.testing.assert_array_equal(s.rows.eta, np.vstack([lean.rows.eta, tail.rows.eta]))
    np.testing.assert_array_equal(s.rows.mu, np.vstack([lean.rows.mu, tail.rows.mu]))
    np.testing.assert_array_equal(s.rows.flags[:, :4],
                                  np.vstack([lean.rows.flags, tail.rows.flags])[:, :4])
    assert s.rows.flags[:, 4].tolist() == [1 if t < 0.4e9 else 2 for t in s.rows.t_ns]
    assert s.events == ("G accepted: G001",)
    assert [(n.level, n.text) for n in s.notes] == [("NOTE", "feels the left knee"),
                                                    ("MARK", "bookmark")]  # fmt: skip
    assert s.info is not None and s.info.user == "anna" and s.info.format == 2


def test_summary_from_the_recording_equals_the_live_one(session):
    path, _, live, _ = session
    again = summarize(path)
    assert again == live
    assert recompute_metrics(path) == live.metrics
    assert [(c.controller, c.model_id) for c in live.controllers] == [("nominal", ""),
                                                                     ("ddpc", "G001")]  # fmt: skip
    assert live.controllers[1].walking_s > 0.5
    assert [n.text for n in live.notes] == ["feels the left knee", "bookmark"]


def test_metrics_agree_with_a_direct_computation_on_the_1khz_states(session):
    """Walking time, steps, e-stops and distance are exact; the error integral on the 20 ms
    rows is within 2 % of the 1 kHz one (an independent, naive computation)."""
    _, states, live, plans = session
    m = live.metrics
    mode = np.array([s.mode for s in states])
    walking = np.isin(mode[:-1], ("walking", "stopping"))  # ZOH: interval takes its start
    assert m.walking_s == pytest.approx(walking.sum() * 1e-3, abs=1e-9)
    assert m.steps == states[-1].step_index - states[0].step_index == 3
    assert m.estops == 1 and m.falls == 0
    assert m.distance_m == pytest.approx(3 * 0.12, abs=1e-9)
    assert m.mean_speed_mps == pytest.approx(0.36 / m.walking_s, rel=1e-12)
    err, plan = 0.0, None
    by_stamp = sorted(plans, key=lambda p: p.stamp)
    for i, s in enumerate(states[:-1]):
        while by_stamp and by_stamp[0].stamp <= s.t:
            plan = by_stamp.pop(0)
        if walking[i] and plan is not None and plan.covers(s.t):
            err += float(np.sum((s.eta - plan.sample(s.t)[0]) ** 2)) * 1e-3
    assert m.tracking_error == pytest.approx(err, rel=0.02)


def test_many_flushes_give_the_same_summary(tmp_path, session):
    _, states, live, _ = session
    again, _ = _record(tmp_path / "f.rrd", states, np.random.default_rng(7), flush_s=0.05)
    assert summarize(tmp_path / "f.rrd").metrics == again.metrics
    assert again.metrics.rows == live.metrics.rows and again.metrics.steps == 3


def test_bad_files_and_notes_are_rejected_clearly(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        read_session(tmp_path / "nope.rrd")
    with pytest.raises(DataError, match=r"cannot read recording .*No recording store"):
        read_session(layout_path("replay"))  # a blueprint file, not a recording
    other = tmp_path / "other.rrd"
    rec = rr.RecordingStream("someone-else", recording_id="x")
    rec.set_sinks(rr.FileSink(str(other)))
    rec.set_time("sim_time", duration=0.5)
    rec.log("foo", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    with pytest.raises(DataError, match="lacks the session streams"):
        read_session(other)
    with pytest.raises(ConfigError, match=r"\.rrd"):
        RecorderConfig(tmp_path / "x.txt", "x")
    r = Recorder(RecorderConfig(tmp_path / "n.rrd", "n"))
    with pytest.raises(ConfigError, match="needs text"):
        r.note("   ", "NOTE")
    with pytest.raises(ConfigError, match="level"):
        r.note("x", "SHOUT")
    r.close()


def test_a_device_clock_restart_keeps_the_session_clock_monotonic(tmp_path):
    """A profile change restarts the simulator at t=0: time goes on, the summary still matches."""
    path = tmp_path / "restart.rrd"
    rec = Recorder(RecorderConfig(path, "restart"))
    rng = np.random.default_rng(1)
    first = _states(rng, 500, t0=5.0)
    second = _states(rng, 500, t0=0.0)  # the new plant's clock
    rec.submit(first[:300], [], None)
    rec.submit(first[300:] + second[:200], [], None)  # the restart inside a batch
    rec.submit(second[200:], [], None)
    rec.close()
    live = rec.summary()
    s = read_session(path)
    assert np.all(np.diff(s.rows.t_ns) > 0)
    assert any("device clock restarted" in e for e in s.events)
    assert summarize(path) == live
    assert live.metrics.duration_s == pytest.approx(0.999, abs=1e-9)
    # the feet jump back with the new plant: that jump is not walked distance
    assert live.metrics.distance_m == pytest.approx(2 * 0.12 + 0 * 0.12, abs=1e-9)


def _v1_file(path, states):
    """A recording as the console wrote it before the lean format: every state, 1 kHz."""
    rec = rr.RecordingStream("exo-ddpc", recording_id="old")
    rec.set_sinks(rr.FileSink(str(path)))
    ns = np.array([round(s.t * 1e9) for s in states], dtype=np.int64)
    idx = [rr.TimeColumn("sim_time", duration=ns.astype("timedelta64[ns]"))]
    eta = np.array([s.eta for s in states])
    mu = np.array([s.mu for s in states])
    cols = {
        "com/left": eta[:, :3], "com/right": eta[:, 3:], "reference/com/left": eta[:, :3],
        "reference/com/right": eta[:, 3:], "cop/left": mu[:, :2], "cop/right": mu[:, 2:],
        "state/mode": np.array([MODE_CODES[s.mode] for s in states], float),
        "state/stance": np.array([s.stance for s in states], float),
        "state/step_index": np.array([s.step_index for s in states], float),
        "state/faults": np.array([s.faults for s in states], float),
    }  # fmt: skip
    for a in range(0, len(states), 40):
        for k, v in cols.items():
            rec.send_columns(k, indexes=[rr.TimeColumn("sim_time", duration=ns[a:a + 40]
                                                       .astype("timedelta64[ns]"))],
                             columns=rr.Scalars.columns(scalars=v[a : a + 40]))  # fmt: skip
    rec.flush()
    rec.disconnect()
    del idx


def test_a_format_1_recording_still_gives_its_metrics(tmp_path):
    states = _states(np.random.default_rng(3), 1000)
    _v1_file(tmp_path / "old.rrd", states)
    s = summarize(tmp_path / "old.rrd")
    assert s.info.format == 1 and s.metrics.rows == 1000
    assert s.metrics.steps == 3 and s.metrics.estops == 1
    assert s.metrics.walking_s == pytest.approx(0.948, abs=1e-9)
    assert s.metrics.tracking_error == 0.0  # the reference equals eta in this file
    assert np.isnan(s.metrics.distance_m)  # format 1 holds no footholds


def test_a_format_1_recording_is_converted_for_the_viewer(tmp_path):
    from console.convert import to_lean
    from console.replay import format_of

    states = _states(np.random.default_rng(3), 1000)
    _v1_file(tmp_path / "old.rrd", states)
    assert format_of(tmp_path / "old.rrd") == 1
    lean = to_lean(tmp_path / "old.rrd", tmp_path / "lean.rrd")
    assert format_of(lean) == 2
    a, b = summarize(tmp_path / "old.rrd").metrics, summarize(lean).metrics
    assert b.rows < a.rows / 10  # 1 kHz -> the 20 ms grid plus changes
    assert (b.steps, b.estops, b.walking_s) == (a.steps, a.estops, a.walking_s)  # changes exact
    assert np.isnan(b.distance_m)


def test_a_recorder_behind_merges_batches_and_bounds_its_backlog(tmp_path, monkeypatch):
    """The console's memory grew without bound when the recorder thread fell behind (one queue
    item per poll): batches waiting under one configuration merge, and beyond max_backlog the
    oldest states are dropped and an event says so."""
    import threading

    gate = threading.Event()
    rec = Recorder(RecorderConfig(tmp_path / "b.rrd", "b", max_backlog=2000))
    orig = rec._log_batch
    monkeypatch.setattr(rec, "_log_batch", lambda b: (gate.wait(), orig(b)))
    states = _states(np.random.default_rng(0), 5000)
    rec.submit(states[:40], [], None)  # taken by the thread, which now waits at the gate
    while rec._queue.pending():
        pass
    for i in range(40, 5000, 40):
        rec.submit(states[i : i + 40], [], None)
    assert len(rec._queue._items) == 1  # one merged batch, not 124 items
    assert rec.backlog() <= 2000 and rec._queue.dropped >= 2960
    gate.set()
    rec.close()
    live = rec.summary()
    s = read_session(tmp_path / "b.rrd")
    assert any("fell behind" in e and "states dropped" in e for e in s.events)
    assert summarize(tmp_path / "b.rrd") == live
