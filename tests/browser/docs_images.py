"""Makes the README screenshots: the console on the real stack, then the replay of its session.

``python -m tests.browser.docs_images [--out docs/img]``: starts the simulated stack, walks on
LIP-MPC (plans, overlaid on the live plots, with no data needed) for a few steps with the
console open in chromium, pushes, saves ``console.png``; then
opens the session's .rrd in the Rerun web viewer with the replay layout, saves ``replay.png``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from console.app import ConsoleApp, ConsoleConfig
from console.latency import freeze_heap
from console.recorder import Recorder, RecorderConfig
from console.session import ConsoleSession
from console.stack_backend import StackBackend, StackConfig
from console.viewer import ViewerConfig, WebViewer
from layouts.blueprints import layout_path
from tests.browser.harness import browser_page, wait_for


def console_shot(data: Path, out: Path, walk_s: float) -> Path:
    """Walks with the console open and saves its screenshot; returns the session .rrd."""
    be = StackBackend(StackConfig(data_dir=data, speed=1.0))
    rrd = data / "sessions" / "docs.rrd"
    rec = Recorder(RecorderConfig(rrd, "docs-session"))
    app = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18700))
    freeze_heap()
    try:
        with browser_page(app.url, 1400, 1150, timeout_s=300) as page:
            page.get_by_role("button", name="E-STOP").wait_for()
            page.get_by_role("tab", name="Tuning").click()  # LIP-MPC: plans without data
            page.get_by_label("Controller", exact=True).click()
            page.get_by_role("option", name="lip", exact=True).click()
            wait_for(lambda: be.planner_status().controller == "lip", "LIP-MPC in force", 300)
            page.get_by_role("tab", name="Walk").click()
            page.get_by_role("button", name="Start walking").click()
            wait_for(lambda: be.latest_state().mode == "walking", "walking", 120)
            walked = be.latest_state().t
            wait_for(lambda: be.latest_state().t - walked >= walk_s, "the walk", 60 * walk_s)
            page.get_by_role("button", name="Push").click()
            time.sleep(1.5)
            page.screenshot(path=str(out / "console.png"))
            page.get_by_role("button", name="Stop walking").click()
            wait_for(lambda: be.latest_state().mode == "standing", "standing", 120.0)
    finally:
        app.close()
        be.close()
        rec.close()
    return rrd


def replay_shot(rrd: Path, out: Path) -> None:
    """Opens the recording in the web viewer with the replay layout and saves a screenshot."""
    with (
        WebViewer([rrd, layout_path("replay")], ViewerConfig(19880, 19095)) as viewer,
        browser_page(viewer.url, 1400, 860) as page,
    ):
        time.sleep(70.0)  # the viewer streams the file in (slowly with software GL)
        page.screenshot(path=str(out / "replay.png"))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--out", type=Path, default=Path("docs/img"))
    p.add_argument("--walk", type=float, default=8.0, help="walking time before the shot [s]")
    p.add_argument("--keep", action="store_true", help="keep the session as /tmp/docs-session.rrd")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        rrd = console_shot(Path(d), args.out, args.walk)
        import shutil

        shutil.copy(rrd, "/tmp/docs-session.rrd") if args.keep else None
        replay_shot(rrd, args.out)
    print(f"wrote {args.out / 'console.png'} and {args.out / 'replay.png'}")


if __name__ == "__main__":
    main()
