"""Polling helper shared by the tests that wait on threads, nodes and processes."""

import time
from collections.abc import Callable


def wait_until(pred: Callable[[], object], timeout: float = 10.0, poll: float = 0.005) -> bool:
    """Polls ``pred`` every ``poll`` [s] until it is truthy or ``timeout`` [s] has passed;
    returns its last value's truth (checked once more at the end)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll)
    return bool(pred())
