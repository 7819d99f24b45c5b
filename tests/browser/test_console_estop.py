"""E-STOP and Stop clicked in chromium while a long action runs, on the real stack.

The simulated exoskeleton, the planner and the bridge as ``ddpc console`` runs them. Each
click is timed to the device's own report of its effect (E-STOP: the latched bit in its
state stream; Stop: its mode leaving walking) and must land within 100 ms, while the long
action (a collection walk, a G rebuild) is still running; the action is then cancelled or
finishes, and the device does not walk again by itself.
"""

from __future__ import annotations

import time

import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.latency import freeze_heap
from console.session import ConsoleSession
from core.types import Fault
from tests.browser.flow import open_tab, set_walks
from tests.browser.harness import browser_page, shot, wait_for
from tests.browser.latch import estopped, install_stamp, locate, not_walking, timed_click

pytestmark = [pytest.mark.browser, pytest.mark.slow]

LIMIT_S = 0.1
"""Click to effect, as the issue asks [s]."""


def _stays_still(be, seconds: float) -> None:
    """The device does not walk again by itself for ``seconds`` [s] of wall time."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        assert be.latest_state().mode != "walking", "the walk restarted by itself"
        time.sleep(0.01)


def _reset(page, be) -> None:
    wait_for(lambda: be.latest_state().mode in ("standing", "estop", "idle"), "a stand", 300.0)
    page.get_by_role("button", name="Reset faults").click()
    wait_for(lambda: not be.latest_state().faults, "faults reset", 300.0)


def _walk(page, be) -> None:
    open_tab(page, "Walk")
    page.get_by_role("button", name="Start walking").click()
    wait_for(lambda: be.latest_state().mode == "walking", "walking", 300.0)


def _rebuild_then(page, be, s: ConsoleSession, button: str, effect):
    """Walks, presses Rebuild G, then ``button`` while the rebuild runs; returns the latch."""
    _walk(page, be)
    at = locate(page, button)  # Stop walking: in tab Walk, where it is clicked
    n_models = len(be.models())
    open_tab(page, "Model")
    page.get_by_role("button", name="Rebuild G").click()
    wait_for(lambda: s.busy == "G rebuild", "the rebuild to start", 300.0)
    if button == "Stop walking":
        open_tab(page, "Walk")
    latch = timed_click(page, be, at, effect, button, s.busy)
    still = s.busy
    wait_for(lambda: len(be.models()) == n_models + 1, "the rebuild to finish", 300.0)
    return latch, still


def test_estop_and_stop_never_wait_for_a_long_action(tmp_path):
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=tmp_path, episode_s=10.0, planner_timeout=2.0))
    s = ConsoleSession(be)
    app = ConsoleApp(s, ConsoleConfig(port=18640, view_hz=20.0, panel_hz=2.0))
    freeze_heap()
    latches = []
    try:
        with browser_page(app.url, 1100, 760, timeout_s=600) as page:
            page.get_by_role("button", name="E-STOP").wait_for()
            install_stamp(page)
            estop_at = locate(page, "E-STOP")
            # 1. E-STOP during a collection walk: latched at once, the collection cancelled.
            open_tab(page, "Data")
            set_walks(page, (0.12,))
            page.get_by_role("button", name="Run data collection").click()
            wait_for(lambda: be.latest_state().mode == "walking", "the collection walk", 300.0)
            latches.append(timed_click(page, be, estop_at, estopped, "E-STOP", "collection"))
            wait_for(lambda: not be.collect_progress().running, "the collection to end", 300.0)
            assert "cancelled" in be.collect_progress().message
            _stays_still(be, 3.0)
            _reset(page, be)
            page.get_by_role("button", name="Run data collection").click()
            wait_for(lambda: be.collect_progress().running, "the collection to start")
            wait_for(lambda: not be.collect_progress().running, "the collection", 300.0)
            assert not be.collect_progress().failed, be.collect_progress().message
            # 2. E-STOP while walking with a G rebuild under way.
            latch, still = _rebuild_then(page, be, s, "E-STOP", estopped)
            latches.append(latch)
            assert still == "G rebuild", "the rebuild ended before the E-STOP: not a test of it"
            assert be.latest_state().faults & Fault.ESTOP
            _stays_still(be, 3.0)
            _reset(page, be)
            # 3. Stop while walking with a G rebuild under way.
            latch, still = _rebuild_then(page, be, s, "Stop walking", not_walking)
            latches.append(latch)
            assert still == "G rebuild"
            wait_for(lambda: be.latest_state().mode == "standing", "the stand", 300.0)
            _stays_still(be, 3.0)
            shot(page, "estop-during-rebuild")
    finally:
        app.close()
        be.close()
    print("click to effect [ms] (browser's own input delay [ms]):",
          [(x.button, x.during, round(x.latency_s * 1e3, 1), round(x.browser_s * 1e3))
           for x in latches])  # fmt: skip
    for x in latches:
        assert x.latency_s <= LIMIT_S, f"{x.button} during {x.during}: {x.latency_s * 1e3:.0f} ms"
