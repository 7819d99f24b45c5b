"""End-to-end: chromium drives the console page; each effect is checked on the backend."""

from __future__ import annotations

import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.fake_backend import FakeBackend
from console.recorder import Recorder, RecorderConfig
from console.replay import recompute_metrics
from console.session import ConsoleSession
from tests.browser.flow import operator_flow
from tests.browser.harness import browser_page

pytestmark = pytest.mark.browser


def test_console_flow_on_fake_backend(tmp_path):
    be = FakeBackend(speed=4.0, data_dir=tmp_path)
    rec = Recorder(RecorderConfig(tmp_path / "fake.rrd", "browser-fake"))
    app = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18600))
    try:
        with browser_page(app.url) as page:
            operator_flow(page, be, "teen-150", "fake")
    finally:
        app.close()
        be.close()
        live = rec.close()
    assert recompute_metrics(tmp_path / "fake.rrd") == live
    assert live.estops == 1 and live.steps >= 2
