"""The console's own DDPC walk, clicked through in chromium on the real stack (slow).

Profile -> collect -> rebuild G -> accept -> controller ddpc -> Start walking, then 60 s of
device time walking without a fall, with the console's default planner timeout (0.5 s) and
nothing latched by itself. As the operator would, on this machine, with the page open.

LIMIT (a torque saturated for 50 ms) is informational: it blocks nothing, and it is the
planner's doing, not a spurious fault. It is allowed during the walk and reported with the
device time it latched (slow run at 1db5d13: latched at the DDPC start, the walk going on);
any other fault fails the test.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from console.app import ConsoleApp, ConsoleConfig
from console.latency import freeze_heap
from console.recorder import Recorder, RecorderConfig
from console.session import ConsoleSession, fault_names
from core.types import Fault
from tests.browser.flow import open_tab, set_walks
from tests.browser.harness import browser_page, shot, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]

WALK_S = 60.0
"""Device time to walk on DDPC [s]."""
PROFILE = "user163_52kg"


def _setup(page, be, timeout: float) -> None:
    page.get_by_role("button", name="E-STOP").wait_for(timeout=300000)
    open_tab(page, "Profile")
    page.get_by_label("Profile", exact=True).click()
    page.get_by_role("option", name=PROFILE, exact=True).click()
    page.get_by_role("button", name="Apply profile").click()
    page.get_by_role("button", name="Confirm profile change").click()
    wait_for(lambda: be.active_profile().name == PROFILE, "the profile", timeout)
    open_tab(page, "Data")
    set_walks(page, (0.10, 0.15))
    page.get_by_role("button", name="Run data collection").click()
    wait_for(lambda: be.collect_progress().running, "the collection to start", timeout)
    wait_for(lambda: not be.collect_progress().running, "the collection", 10 * timeout)
    assert not be.collect_progress().failed, be.collect_progress().message
    open_tab(page, "Model")
    page.get_by_role("button", name="Rebuild G").click()
    wait_for(lambda: be.candidate() is not None, "a candidate G", timeout)
    page.get_by_role("button", name="Accept G").click()
    wait_for(lambda: any(m.active for m in be.models()), "G accepted", timeout)
    open_tab(page, "Tuning")
    page.get_by_label("Controller", exact=True).click()
    page.get_by_role("option", name="ddpc", exact=True).click()
    wait_for(lambda: be.planner_status().controller == "ddpc", "DDPC in force", timeout)


def test_ddpc_walks_a_minute_in_the_console(tmp_path):
    from console.stack_backend import StackBackend, StackConfig

    be = StackBackend(StackConfig(data_dir=tmp_path))  # the console's defaults
    rec = Recorder(RecorderConfig(tmp_path / "ddpc.rrd", "browser-ddpc"))
    s = ConsoleSession(be, rec)
    try:  # a page that fails to build must not leave the stack's processes running
        app = ConsoleApp(s, ConsoleConfig(port=18680))
    except BaseException:
        be.close()
        raise
    freeze_heap()
    timeout = 300.0
    seen: dict[str, int] = {}
    after_collect: list[str] = []
    limit_at: float | None = None
    try:
        with browser_page(app.url, 1100, 760, timeout_s=2 * timeout) as page:
            try:
                _setup(page, be, timeout)
                # the collection's excitation may saturate a torque on the realistic plant
                # (LIMIT, latched, informational): the operator resets it, as the page says;
                # anything else latched by then fails the test
                after_collect = fault_names(be.latest_state().faults)
                assert set(after_collect) <= {"LIMIT"}, after_collect
                if after_collect:
                    open_tab(page, "Walk")
                    page.get_by_role("button", name="Reset faults").click()
                    wait_for(lambda: not be.latest_state().faults, "the reset", timeout)
                open_tab(page, "Walk")
                page.get_by_role("button", name="Start walking").click()
                wait_for(lambda: be.latest_state().mode == "walking", "walking", timeout)
                t0, wall0 = be.latest_state().t, time.monotonic()
                while be.latest_state().t - t0 < WALK_S:
                    st = be.latest_state()
                    seen[st.mode] = seen.get(st.mode, 0) + 1
                    assert st.mode == "walking", f"{st.mode} after {st.t - t0:.1f} s walking"
                    if st.faults & Fault.LIMIT and limit_at is None:
                        limit_at = st.t - t0
                    others = st.faults & ~Fault.LIMIT
                    assert not others, f"{fault_names(st.faults)} after {st.t - t0:.1f} s"
                    p = be.latest_plan()
                    if p is not None:
                        seen[p.source] = seen.get(p.source, 0) + 1
                    time.sleep(0.05)
                wall = time.monotonic() - wall0
                shot(page, "ddpc-console-walk")
            except BaseException:
                shot(page, "ddpc-console-failure")
                raise
    finally:
        app.close()
        ps = be.planner_status()
        dev = be.client.status("device")
        be.close()
        live = rec.close()
    info = dev.info if dev is not None else {}
    print(f"DDPC console walk: {live.steps} steps, {live.distance_m:.2f} m in {WALK_S:g} s "
          f"device time ({wall:.0f} s wall, {WALK_S / wall:.2f}x real time); QP max "
          f"{ps.solve_ms_max:.1f} ms; planner heartbeat max gap {info.get('planner_hb_max_gap_ms')}"
          f" ms; plans seen by source {seen}; refresh errors {app.errors}; latched after the "
          f"collection (reset): {after_collect or 'none'}; LIMIT latched while walking at: "
          f"{'never' if limit_at is None else f'{limit_at:.2f} s'}")  # fmt: skip
    assert live.falls == 0 and live.steps >= 0.8 * WALK_S
    assert seen.get("ddpc", 0) > 0.9 * sum(seen.get(k, 0) for k in ("ddpc", "nominal"))
    assert np.isfinite(live.tracking_error)
