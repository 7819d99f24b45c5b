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


def _exited(proc) -> bool:
    """True once ``proc`` (a ``psutil.Process``) has exited: gone, or a zombie. A zombie has
    ended and freed everything but its table entry; an orphan's entry waits for PID 1 to reap
    it, which in this machine's container init takes up to ~2 s and is not the program's time."""
    import psutil

    try:
        return proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def wait_exited(procs: list, timeout: float, poll: float = 0.002) -> list:
    """Waits up to ``timeout`` [s] for every ``psutil.Process`` in ``procs`` to exit (see
    :func:`_exited`); returns those still running."""
    end = time.monotonic() + timeout
    alive = list(procs)
    while alive and time.monotonic() < end:
        alive = [p for p in alive if not _exited(p)]
        if alive:
            time.sleep(poll)
    return [p for p in alive if not _exited(p)]
