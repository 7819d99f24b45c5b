"""E-STOP and Stop clicked in chromium while a long action runs, on the real stack.

The simulated exoskeleton, the planner and the bridge as ``ddpc console`` runs them. Each
click is timed to the device's own report of its effect (E-STOP: the latched bit in its
state stream; Stop: its mode leaving walking) and must land within 100 ms, while the long
action (a collection walk, a G rebuild) is still running; the action is then cancelled or
finishes, and the device does not walk again by itself. The long actions are started with
the session calls their buttons make (in another tab: on a loaded 2-core machine switching
tabs in software-rendered chromium takes minutes); the E-STOP and Stop are clicked on the
page.
"""

from __future__ import annotations

import threading
import time

import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.latency import freeze_heap
from console.session import ConsoleSession, fault_names
from core.types import Fault
from tests.browser.harness import browser_page, shot, wait_for
from tests.browser.latch import estopped, install_stamp, not_walking, timed_click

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
    seen: set[str] = set()

    def stood() -> bool:
        st = be.latest_state()
        seen.add(f"{st.mode} (faults {', '.join(fault_names(st.faults)) or '-'})")
        return st.mode in ("standing", "idle")

    try:
        wait_for(stood, "a stand", 300.0)
    except AssertionError as e:  # say what the device did instead
        raise AssertionError(f"{e}; the device was: {sorted(seen)}") from None
    page.get_by_role("button", name="Reset faults").click()
    wait_for(lambda: not be.latest_state().faults, "faults reset", 300.0)


def _walk(page, be) -> None:
    page.get_by_role("button", name="Start walking").click()
    wait_for(lambda: be.latest_state().mode == "walking", "walking", 300.0)


class Rebuilds:
    """G rebuilds one after the other in a thread, as the *Rebuild G* button runs one (the
    button is in another tab: on a loaded machine switching tabs takes minutes)."""

    def __init__(self, s: ConsoleSession) -> None:
        self.s, self.stop, self.done = s, threading.Event(), 0
        ids = [d.id for d in s.backend.datasets()]
        self.thread = threading.Thread(target=self._run, args=(ids,), daemon=True)
        self.thread.start()
        wait_for(lambda: s.busy == "G rebuild", "the rebuild to start", 60.0)

    def _run(self, ids) -> None:
        while not self.stop.is_set():
            assert self.s.fit_model(ids).ok
            self.done += 1

    def end(self) -> int:
        self.stop.set()
        self.thread.join(300.0)
        return self.done


def _during_rebuild(page, be, s: ConsoleSession, at, button: str, effect):
    """Walks, runs G rebuilds, clicks ``button`` during one; returns the latch."""
    _walk(page, be)
    rebuilds = Rebuilds(s)
    latch = timed_click(page, be, at, effect, button, s.busy)
    still = s.busy
    assert rebuilds.end() >= 1
    return latch, still


def test_estop_and_stop_never_wait_for_a_long_action(tmp_path):
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=tmp_path, episode_s=10.0, planner_timeout=2.0))
    s = ConsoleSession(be)
    try:  # a page that fails to build must not leave the stack's processes running
        app = ConsoleApp(s, ConsoleConfig(port=18640, view_hz=20.0, panel_hz=2.0))
    except BaseException:
        be.close()
        raise
    freeze_heap()
    latches = []
    try:
        with browser_page(app.url, 1100, 760, timeout_s=600) as page:
            page.get_by_role("button", name="E-STOP").wait_for()
            install_stamp(page)  # tab Walk stays open; buttons located before each click (a
            estop_at = stop_at = None  # message shown above Stop walking moves it)
            # 1. E-STOP during a collection walk: latched at once, the collection cancelled.
            assert s.start_collect([0.12]).ok
            wait_for(lambda: be.latest_state().mode == "walking", "the collection walk", 300.0)
            latches.append(timed_click(page, be, estop_at, estopped, "E-STOP", "collection"))
            wait_for(lambda: not be.collect_progress().running, "the collection to end", 300.0)
            assert "cancelled" in be.collect_progress().message
            _stays_still(be, 3.0)
            _reset(page, be)
            assert s.start_collect([0.12, 0.15]).ok  # rebuild data: one walk holds 378 < T=400
            wait_for(lambda: not be.collect_progress().running, "the collection", 600.0)
            assert not be.collect_progress().failed, be.collect_progress().message
            # 2. E-STOP while walking with a G rebuild under way.
            latch, still = _during_rebuild(page, be, s, estop_at, "E-STOP", estopped)
            latches.append(latch)
            assert still == "G rebuild", "the rebuild ended before the E-STOP: not a test of it"
            assert be.latest_state().faults & Fault.ESTOP
            _stays_still(be, 3.0)
            _reset(page, be)
            # 3. Stop while walking with a G rebuild under way.
            latch, still = _during_rebuild(page, be, s, stop_at, "Stop walking", not_walking)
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
