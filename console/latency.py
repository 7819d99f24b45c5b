"""Process-wide settings that keep the console's real-time threads from stalling.

A full (generation 2) garbage collection walks every Python object; after importing MuJoCo,
Pinocchio, Rerun and Viser that takes 60-130 ms on this class of machine, long enough to miss
planner heartbeats and to lose ~100 ms of the 1 kHz state stream. :func:`freeze_heap` moves
everything alive after start-up into the permanent generation (never scanned again) and
raises the young-generation threshold, so collections only ever walk what was allocated since;
it also shortens the GIL switch interval so the bridge's receive callbacks are not held up.
:func:`lower_thread_priority` lowers the CPU priority of the console's own bulk threads (the
page refresh, the Rerun recorder) so that, when the cores are short, the device and planner
processes and the console's E-STOP path (its receive and web threads) are served first.
"""

from __future__ import annotations

import os
import sys
import threading

GEN0_THRESHOLD = 50_000
"""Allocations between young collections (Python's default is 700) [-]."""
SWITCH_INTERVAL = 0.0005
"""GIL hand-over interval (Python's default 5 ms would let a busy thread delay the Zenoh
callbacks that receive the 1 kHz state stream) [s]."""


def freeze_heap() -> None:
    """Collects once, then freezes the surviving objects out of later collections."""
    from bridge.cli_support import freeze_heap as freeze

    freeze(GEN0_THRESHOLD)
    sys.setswitchinterval(SWITCH_INTERVAL)


BULK_NICE = 5
"""Nice increment of the console's bulk threads [-] (Linux: per thread)."""
BULK_THREADS = ("console-refresh", "rerun-recorder")
"""Names of the console's bulk threads."""


def lower_thread_priority(names: tuple[str, ...] = BULK_THREADS, nice: int = BULK_NICE) -> int:
    """Raises the nice value of the running threads called ``names`` by ``nice`` (Linux sets
    it per thread; elsewhere nothing happens); returns how many were lowered."""
    if not sys.platform.startswith("linux"):
        return 0
    done = 0
    for th in threading.enumerate():
        if th.name in names and th.native_id is not None:
            try:
                now = os.getpriority(os.PRIO_PROCESS, th.native_id)
                os.setpriority(os.PRIO_PROCESS, th.native_id, min(19, now + nice))
                done += 1
            except OSError:  # the thread just ended
                pass
    return done
