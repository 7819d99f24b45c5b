"""Process-wide settings that keep the console's real-time threads from stalling.

A full (generation 2) garbage collection walks every Python object; after importing MuJoCo,
Pinocchio, Rerun and Viser that takes 60-130 ms on this class of machine, long enough to miss
planner heartbeats and to lose ~100 ms of the 1 kHz state stream. :func:`freeze_heap` moves
everything alive after start-up into the permanent generation (never scanned again) and
raises the young-generation threshold, so collections only ever walk what was allocated since;
it also shortens the GIL switch interval so the bridge's receive callbacks are not held up.
"""

from __future__ import annotations

import gc
import sys

GEN0_THRESHOLD = 50_000
"""Allocations between young collections (Python's default is 700) [-]."""
SWITCH_INTERVAL = 0.0005
"""GIL hand-over interval (Python's default 5 ms would let a busy thread delay the Zenoh
callbacks that receive the 1 kHz state stream) [s]."""


def freeze_heap() -> None:
    """Collects once, then freezes the surviving objects out of later collections."""
    gc.collect()
    gc.freeze()
    _, g1, g2 = gc.get_threshold()
    gc.set_threshold(GEN0_THRESHOLD, g1, g2)
    sys.setswitchinterval(SWITCH_INTERVAL)
