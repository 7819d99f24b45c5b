"""Makes the README screenshots of the trends and the run comparison (synthetic sessions).

``python -m tests.browser.docs_sessions [--out docs/img]``: records a few synthetic sessions
of one user (:mod:`tests.bench.synthetic`: the toy walker, no simulator) of different
lengths, appends their summaries to the user's history, then

* opens the console (fake backend) for that user in chromium, expands *Trends of this user*
  in the Session tab and saves ``trends.png``; ``ddpc summary --user NAME --png`` writes
  ``trends-cli.png`` from the same history;
* writes the comparison recording of two of the sessions (``ddpc replay A.rrd B.rrd``: aligned
  on walk start, CoM/CoP/steps overlaid), opens it in the Rerun web viewer with the compare
  layout and saves ``compare.png``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from console.app import ConsoleApp, ConsoleConfig
from console.compare import write_comparison
from console.fake_backend import FakeBackend
from console.recorder import Recorder, RecorderConfig
from console.replay import summarize
from console.session import ConsoleSession
from console.viewer import ViewerConfig, WebViewer
from layouts.blueprints import layout_path
from store.history import SessionHistory
from tests.bench import synthetic
from tests.browser.flow import open_tab
from tests.browser.harness import browser_page

USER = "anna"
SESSIONS = ((40.0, 5.0, 0), (70.0, 8.0, 1), (55.0, 4.0, 2), (90.0, 6.0, 3), (110.0, 5.0, 4))
"""(length [s], standing before the walk [s], seed) of each synthetic session."""


def make_history(data: Path) -> list[Path]:
    """Records the sessions and appends them to the user's history; returns their files."""
    files, history = [], SessionHistory(data)
    for i, (seconds, walk_from, seed) in enumerate(SESSIONS):
        path = data / "sessions" / f"{USER}-{i + 1}.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        rec = Recorder(RecorderConfig(path, f"{USER}-session-{i + 1}", user=USER))
        for states, plans, status in synthetic.batches(seconds, walk_from, seed):
            rec.submit(states, plans, status)
            if rec.backlog() > 8000:
                rec.wait_idle()
        rec.close()
        history.append(USER, summarize(path).as_dict())
        files.append(path)
    return files


def trends_shot(data: Path, out: Path) -> None:
    """The Session tab of the user's console with the trends expanded."""
    be = FakeBackend(speed=4.0, data_dir=data / "fake")
    rec = Recorder(RecorderConfig(data / "live.rrd", "docs-trends", user=USER))
    app = ConsoleApp(ConsoleSession(be, rec), ConsoleConfig(port=18740, data_dir=data))
    try:
        with browser_page(app.url, 1280, 1500, timeout_s=300) as page:
            page.get_by_role("button", name="E-STOP").wait_for()
            open_tab(page, "Session")
            page.get_by_text("Trends of this user").first.click()
            page.get_by_text(f"session(s) of {USER}").first.wait_for()
            time.sleep(3.0)
            page.screenshot(path=str(out / "trends.png"))
    finally:
        app.close()
        be.close()
        rec.close()
    cmd = [sys.executable, "-m", "ddpc", "summary", "--data", str(data), "--user", USER,
           "--png", str(out / "trends-cli.png")]  # fmt: skip
    subprocess.run(cmd, check=True)


def compare_shot(a: Path, b: Path, data: Path, out: Path) -> None:
    """The comparison of two sessions in the web viewer with the compare layout."""
    path, _ = write_comparison([a, b], data / "compare.rrd")
    with (
        WebViewer([path, layout_path("compare")], ViewerConfig(19882, 19097)) as viewer,
        browser_page(viewer.url, 1400, 860) as page,
    ):
        time.sleep(70.0)  # the viewer streams the file in (slowly with software GL)
        page.screenshot(path=str(out / "compare.png"))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--out", type=Path, default=Path("docs/img"))
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        files = make_history(Path(d))
        trends_shot(Path(d), args.out)
        compare_shot(files[1], files[3], Path(d), args.out)
    names = ("trends.png", "trends-cli.png", "compare.png")
    print(f"wrote {', '.join(str(args.out / n) for n in names)}")


if __name__ == "__main__":
    main()
