"""The Viser app on the fake backend, driven through its panels (no browser)."""

import time
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import viser

from console.app import ConsoleApp, ConsoleConfig, guide_md
from console.fake_backend import FakeBackend
from console.fake_walker import ANKLE_H
from console.recorder import Recorder, RecorderConfig
from console.session import ConsoleSession
from console.ui_plots import MAX_POINTS, LivePlots
from console.view3d import geom_mesh, plan_segments
from core.errors import ConfigError, ModelError
from core.types import ExoState, PlanSegment


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    d = tmp_path_factory.mktemp("console")
    be = FakeBackend(speed=5.0, data_dir=d)
    rec = Recorder(RecorderConfig(d / "s.rrd", "app-test"))
    a = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18480))
    yield a
    a.close()
    be.close()
    rec.close()


def test_binds_loopback(app):
    assert app.url.startswith("http://127.0.0.1:")
    assert app.port >= 18480


def test_typed_invalid_hyperparameter_is_refused_and_shown(app):
    be = app.session.backend
    before = be.hyper()
    app.hyper.fields["N"].value = -3
    app.hyper._apply(None)
    assert be.hyper() == before
    assert "REFUSED" in app.hyper.msg.content and "N must be a positive integer" in (
        app.hyper.msg.content
    )
    assert app.hyper.fields["N"].value == -3  # the rejected edit stays visible
    app.hyper.fields["T_ini"].value = 0
    app.hyper.fields["N"].value = 20
    app.hyper._apply(None)
    assert "T_ini must be a positive integer" in app.hyper.msg.content  # as the page spells it
    app.hyper.fields["T_ini"].value = 10
    app.hyper.fields["Q"][0].value = 300.0
    app.hyper.fields["N"].value = 30
    app.hyper._apply(None)
    assert be.hyper()["N"] == 30 and be.hyper()["Q"][0] == 300.0 and "OK" in app.hyper.msg.content


def test_every_field_has_a_unit():
    from core.hyper_fields import FIELDS

    for f in FIELDS:
        assert f.label.endswith("]") and "[" in f.label
    assert [f.label for f in FIELDS if f.key == "dt"] == ["dt [s]"]
    assert [f.label for f in FIELDS if f.key == "T_ini"] == ["T_ini [samples]"]


def test_stale_messages_clear():
    from console.session import ActionResult
    from console.ui_common import OK_TTL, MessageBox

    server = viser.ViserServer(host="127.0.0.1", port=18495)
    try:
        box = MessageBox(server.gui)
        box.show(ActionResult(True, "walking: step 0.120 m"), fault_edges=3)
        box.expire(fault_edges=3)
        assert "walking" in box.content
        box.expire(fault_edges=4)  # a fault was latched since: the OK no longer holds
        assert box.content == ""
        box.show(ActionResult(True, "faults reset"), fault_edges=4)
        box.expire(4, now=time.monotonic() + OK_TTL + 1)
        assert box.content == ""
        box.show(ActionResult(False, "refused: stand first"), fault_edges=4)
        box.expire(9)  # a refusal stays until it times out
        assert "refused" in box.content
    finally:
        server.stop()


def test_guide_walks_the_operator_through_the_steps(app):
    assert guide_md(app.session).startswith("Step 1/4")


def test_view_poses_feet_from_joint_state(app):
    time.sleep(0.3)
    st = app.session.backend.latest_state()
    app.view.update(st, app.session.backend.latest_plan())
    m = app.view._model
    soles = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX][1:]
    for g, foot in zip(soles, (st.foot_l, st.foot_r), strict=True):
        pos, _ = app.view.geom_pose(g)
        # toy sole box centre: 5 cm ahead of the ankle, half its height above the ground
        np.testing.assert_allclose(pos, foot + np.array([0.05, 0.0, ANKLE_H / 2]), atol=1e-9)
    assert len(app.view.nodes.geoms) == 7


def test_fallen_device_is_hidden_and_stale_plans_dropped(app):
    view = app.view
    st = app.session.backend.latest_state()
    eta = np.tile(st.eta, (20, 1))
    plan = PlanSegment(st.t, 0.02, eta, np.zeros((20, 4)), source="ddpc", stamp=st.t)
    view.update(st, plan)
    assert view.shown and view.plan_shown
    later = replace(st, t=plan.t_end + 0.1)
    view.update(later, plan)  # the plan no longer covers the device's time
    assert not view.plan_shown
    upside_down = replace(st, mode="fallen", base=np.array([0.3, 0.0, -0.4, 0.0, 1.0, 0.0, 0.0]))
    view.update(upside_down, plan)
    assert not view.shown and not view.plan_shown
    view.update(st, None)  # reset: stands again
    assert view.shown


def test_plots_overlay_the_plan_and_pause(app):
    plots = app.plots
    st = app.session.backend.latest_state()
    eta = np.tile(st.eta + 0.01, (50, 1))
    plan = PlanSegment(st.t, 0.02, eta, np.zeros((50, 4)), source="ddpc", stamp=st.t)
    states = tuple(replace(st, t=st.t + 0.02 * k, seq=st.seq + k) for k in range(1, 20))
    plots.add(states, (plan,))
    data = plots._data(0)
    np.testing.assert_allclose(data[5][-1], st.eta[0] + 0.01)  # plan CoM x rel. L
    np.testing.assert_allclose(data[1][-1], st.eta[0])  # measured CoM x rel. L
    plots.paused.value = True
    before = plots.com_plot.data
    plots.add(tuple(replace(s, t=s.t + 1.0) for s in states), ())
    plots.flush()
    assert plots.com_plot.data is before  # paused: the page keeps what it shows
    plots.paused.value = False


def test_plot_window_shows_up_to_a_minute_in_bounded_points(app):
    plots = LivePlots(app.server.gui)  # its own plots: the app's are fed by the live device
    st = app.session.backend.latest_state()
    states = tuple(replace(st, t=0.01 * k, seq=k) for k in range(9000))  # 90 s at 100 Hz
    plots.add(states, ())
    spans = {}
    for w in ("6", "20", "60"):
        plots.window.value = w
        t = plots._data(0)[0]
        spans[w] = (t[-1] - t[0], len(t))
    for w, (span, n) in spans.items():
        assert abs(span - float(w)) < 0.1 and n <= MAX_POINTS, (w, span, n)


def test_plan_path_is_placed_on_the_stance_foot():
    st = ExoState(foot_l=np.array([1.0, 0.1, 0.0]), foot_r=np.array([1.2, -0.1, 0.0]))
    eta = np.tile([0.0, -0.1, 0.8, -0.2, 0.1, 0.8], (3, 1))
    seg = plan_segments(PlanSegment(0.0, 0.02, eta, np.zeros((3, 4)), stance=1), st)
    assert seg.shape == (2, 2, 3)
    np.testing.assert_allclose(seg[0, 0], [1.0, 0.0, 0.8], atol=1e-6)


def test_geom_mesh_and_config_errors():
    with pytest.raises(ModelError, match="not drawable"):
        geom_mesh(int(mujoco.mjtGeom.mjGEOM_HFIELD), np.ones(3))
    v, f = geom_mesh(int(mujoco.mjtGeom.mjGEOM_CAPSULE), np.array([0.05, 0.2, 0]))
    assert v[:, 2].min() == pytest.approx(-0.25) and v[:, 2].max() == pytest.approx(0.25)
    assert f.max() < len(v)
    with pytest.raises(ConfigError, match="view_hz"):
        ConsoleConfig(view_hz=10.0)


def test_collection_walks_and_dataset_picks(app):
    """The walks are number fields (0: none); the datasets to fit G from are checkboxes."""
    be = app.session.backend
    data, model = app.data, app.model
    data.lengths[0].value, data.lengths[1].value, data.lengths[2].value = 0.0, 0.0, 0.0
    data._run(None)
    assert "REFUSED" in data.msg.content and "at least one walk" in data.msg.content
    data.lengths[0].value, data.lengths[1].value = 0.10, 0.15
    data._run(None)
    assert "OK" in data.msg.content
    deadline = time.monotonic() + 30
    while (len(be.datasets()) < 2 or be.collect_progress().running) and time.monotonic() < deadline:
        time.sleep(0.05)
    model.refresh()
    assert list(model.picks) == [d.id for d in be.datasets()][: len(model.picks)]
    assert all(box.value for box in model.picks.values())
    first = next(iter(model.picks))
    for ds, box in model.picks.items():
        box.value = ds == first
    model._rebuild(None)
    cand = be.candidate()
    assert cand is not None and cand.datasets == (first,)
    assert "Candidate (not running until accepted)" in model.report.content


def test_the_page_builds_before_the_planner_reports(tmp_path, monkeypatch):
    # The stack backend reports controller "?" until the planner's first status: the console's
    # page, built then, raised viser's ValueError ('?' is not one of the options).
    be = FakeBackend(speed=5.0, data_dir=tmp_path)
    reported = {"name": "?"}
    real = be.planner_status
    monkeypatch.setattr(be, "planner_status", lambda: replace(real(), controller=reported["name"]))
    a = ConsoleApp(ConsoleSession(be), ConsoleConfig(port=18490))
    try:
        assert a.hyper.controller.value == "nominal"  # the stack's first controller
        reported["name"] = "ddpc"
        a.hyper.sync()
        assert a.hyper.controller.value == "ddpc"  # the planner's report, once it comes
    finally:
        a.close()
        be.close()
