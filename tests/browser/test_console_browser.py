"""End-to-end: chromium drives the console page; each effect is checked on the backend."""

from __future__ import annotations

import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.fake_backend import FakeBackend
from console.latency import freeze_heap
from console.recorder import Recorder, RecorderConfig
from console.replay import recompute_metrics
from console.session import ConsoleSession
from tests.browser.flow import operator_flow
from tests.browser.harness import browser_page

pytestmark = pytest.mark.browser


def test_console_flow_on_fake_backend(tmp_path):
    be = FakeBackend(speed=8.0, data_dir=tmp_path)
    rec = Recorder(RecorderConfig(tmp_path / "fake.rrd", "browser-fake"))
    app = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18600, view_hz=20.0, panel_hz=2.0))
    try:
        with browser_page(app.url) as page:
            operator_flow(page, be, "teen-150", "fake")
    finally:
        app.close()
        be.close()
        live = rec.close()
    assert recompute_metrics(tmp_path / "fake.rrd") == live
    assert live.estops == 1 and live.steps >= 2


@pytest.mark.slow
def test_console_flow_on_the_real_stack(tmp_path):
    """The simulated exoskeleton, planner and bridge, paced at real time.

    The planner timeout is relaxed to 2 s: on a shared 2-core machine a loaded planner
    process misses 0.5 s of heartbeats now and then, which (rightly) latches PLANNER_LOST.
    """
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=tmp_path, speed=1.0, episode_s=8.0, planner_timeout=2.0))
    rec = Recorder(RecorderConfig(tmp_path / "stack.rrd", "browser-stack"))
    try:  # a page that fails to build must not leave the stack's processes running
        app = ConsoleApp(ConsoleSession(be, rec),
                         ConsoleConfig(port=18620, view_hz=20.0, panel_hz=2.0))
    except BaseException:
        be.close()
        raise
    freeze_heap()  # as `ddpc console` does: no 100 ms full collections under the stream
    try:
        with browser_page(app.url, 1100, 760) as page:  # less software rasterising
            # E-stop as soon as DDPC plans drive the walk. At this commit the project's DDPC
            # falls within about a second on the full simulator (so does `ddpc walk
            # --controller ddpc --collect`): a fall before the stop is allowed and counted.
            operator_flow(page, be, "user163_52kg", "stack", 120.0, steps=0, allow_fall=True)
    finally:
        app.close()
        be.close()
        live = rec.close()
    assert recompute_metrics(tmp_path / "stack.rrd") == live
    assert live.estops == 1 and live.walking_s > 0 and live.falls <= 1
    assert [m.N for m in be.store.models()][-1] == 25  # G refitted for the new N
