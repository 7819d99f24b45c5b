"""Click-to-effect timing on the real stack: a button clicked in chromium, the device's own
state stream watched for the effect (E-STOP latched, walk stopped).

The click is a raw mouse click at the button's centre (located beforehand, so Playwright's
actionability checks are not timed); the clock starts just before it. The effect is read
from the device's states as the console's bridge client receives them, by a thread polling
every 0.5 ms, independently of the console's own action path.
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
    """Click to the first state showing the effect [s] (inf: not within the timeout)."""
    during: str
    """The long action running at the click ("" for none)."""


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
                self.at = time.perf_counter()
                return
            time.sleep(0.0005)

    def wait(self, timeout: float) -> float | None:
        """The time the effect was seen (perf_counter), None after ``timeout`` [s]."""
        self._thread.join(timeout)
        self._stop.set()
        return self.at


def estopped(st: ExoState) -> bool:
    """The device latched the E-STOP."""
    return bool(st.faults & Fault.ESTOP)


def not_walking(st: ExoState) -> bool:
    """The device left walking (stopping, standing, estop...)."""
    return st.mode != "walking"


def timed_click(page, be, name: str, effect: Callable[[ExoState], bool], during: str = "",
                timeout: float = 5.0) -> Latch:  # fmt: skip
    """Clicks button ``name`` and times it until ``effect`` shows in the device's states."""
    box = page.get_by_role("button", name=name, exact=True).bounding_box()
    assert box is not None, f"button {name} not on screen"
    watch = Watch(be.latest_state, effect)
    t0 = time.perf_counter()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    at = watch.wait(timeout)
    return Latch(name, (at - t0) if at is not None else float("inf"), during)
