"""Playwright driving of the console page (Debian chromium, never ``playwright install``)."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
"""Debian's chromium (scripts/install.sh installs it)."""
ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
"""Where screenshots go (git-ignored; CI keeps them as artifacts)."""


@contextmanager
def browser_page(
    url: str, width: int = 1280, height: int = 820, timeout_s: float = 180.0
) -> Iterator:
    """A headless chromium page on ``url`` with the console's GUI loaded."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(
            profile, headless=True, executable_path=CHROMIUM, args=ARGS,
            viewport={"width": width, "height": height},
        )  # fmt: skip
        try:
            page = ctx.new_page()
            page.set_default_timeout(timeout_s * 1000)  # software GL on 2 shared cores is slow
            page.goto(url)
            yield page
        finally:
            ctx.close()


@contextmanager
def browser_pages(
    pages: list[tuple[str, int, int]], timeout_s: float = 180.0
) -> Iterator[list]:
    """Several pages of one headless chromium, each ``(url, width, height)`` in its own
    window (Playwright's sync API allows one instance per thread; a background tab of one
    window would not render), none throttled in the background."""
    from playwright.sync_api import sync_playwright

    args = [*ARGS, "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
            "--disable-backgrounding-occluded-windows"]  # fmt: skip
    with sync_playwright() as p:
        browser = p.chromium.launch(headless=True, executable_path=CHROMIUM, args=args)
        try:
            out = []
            for url, width, height in pages:
                page = browser.new_context(viewport={"width": width, "height": height}).new_page()
                page.set_default_timeout(timeout_s * 1000)
                page.goto(url)
                out.append(page)
            yield out
        finally:
            browser.close()


def wait_for(cond: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
    """Polls ``cond`` until true; fails the test naming ``what`` after ``timeout`` [s]."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:g} s waiting for: {what}")


def shot(page, name: str, timeout_s: float = 120.0) -> Path | None:
    """Saves a screenshot under artifacts/ and returns its path; None (and a note) when the
    browser cannot render one in ``timeout_s`` [s]: a screenshot is evidence, not a check."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    try:
        page.screenshot(path=str(path), timeout=timeout_s * 1000)
    except Exception as exc:  # playwright's TimeoutError; the test's own checks decide
        print(f"no screenshot {name}: {type(exc).__name__}: {str(exc)[:120]}")
        return None
    return path
