"""Click-to-effect timing on the real stack: a button clicked in chromium, the device's own
state stream watched for the effect (E-STOP latched, walk stopped).

The click is a raw mouse click at the button's centre (located beforehand, so Playwright's
actionability checks are not timed). The clock starts when the page itself sees the click (a
capturing listener stamps ``Date.now()`` before the button's handler sends it to the
console): on a loaded machine the browser may take seconds to process the input at all,
which is the browser's delay, not the console's (it is reported apart, from the moment the
test clicks). The effect is read from the device's states as the console's bridge client
receives them, by a thread polling every 0.5 ms, independently of the console's own action
path.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from core.types import ExoState, Fault


@dataclass(frozen=True)
class Latch:
    """One timed click."""

    button: str
    """Button clicked."""
    latency_s: float
    """The page's click to the first state showing the effect [s] (inf: none in time)."""
    during: str
    """The long action running at the click ("" for none)."""
    browser_s: float = 0.0
    """The test's click to the page seeing it (the browser's own input delay) [s]."""


class Watch:
    """Polls ``latest()`` in a thread until ``effect(state)`` holds; records when."""

    def __init__(self, latest: Callable[[], ExoState | None], effect: Callable[[ExoState], bool]):
        self._latest, self._effect = latest, effect
        self.at: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            st = self._latest()
            if st is not None and self._effect(st):
                self.at = time.time()
                return
            time.sleep(0.0005)

    def wait(self, timeout: float) -> float | None:
        """The wall time the effect was seen (time.time), None after ``timeout`` [s]."""
        self._thread.join(timeout)
        self._stop.set()
        return self.at


def estopped(st: ExoState) -> bool:
    """The device latched the E-STOP."""
    return bool(st.faults & Fault.ESTOP)


def not_walking(st: ExoState) -> bool:
    """The device left walking (stopping, standing, estop...)."""
    return st.mode != "walking"


def locate(page, name: str) -> tuple[float, float]:
    """The centre of button ``name`` (read once: on a loaded machine a lookup takes seconds)."""
    box = page.get_by_role("button", name=name, exact=True).bounding_box()
    assert box is not None, f"button {name} not on screen"
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def install_stamp(page) -> None:
    """Makes the page stamp every click it sees (capture phase: before the button's handler)."""
    page.evaluate(STAMP_JS)


def timed_click(page, be, at: tuple[float, float] | None, effect: Callable[[ExoState], bool],
                name: str, during: str = "", timeout: float = 5.0) -> Latch:  # fmt: skip
    """Clicks at ``at`` (a :func:`locate` result; None: button ``name`` located now, before
    the clock starts: a message shown above it moves it) and times it until ``effect`` shows
    in the device's states (:func:`install_stamp` must have run on the page)."""
    if at is None:
        at = locate(page, name)
    watch = Watch(be.latest_state, effect)
    t0 = time.time()
    page.mouse.click(*at)
    seen = watch.wait(timeout)
    n, clicked = page.evaluate("[window.__clicks.length, window.__clicks.slice(-1)[0]]")
    assert n >= 1, "the page saw no click"
    clicked /= 1000.0  # the page's clock is the machine's
    latency = (seen - clicked) if seen is not None else float("inf")
    return Latch(name, latency, during, clicked - t0)


STAMP_JS = """() => { if (!window.__clicks) { window.__clicks = [];
    document.addEventListener('click', () => { window.__clicks.push(Date.now()); }, true); } }"""
"""Stamps the time of every click the page sees (before the button's own handler)."""
