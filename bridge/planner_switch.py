"""A planner that can be swapped between planning cycles without interrupting control.

The planner node calls :meth:`observe` for every state and :meth:`plan` once per replanning
slot, from its worker thread. :meth:`SwitchingPlanner.swap` (any thread) installs a new
planner under the same lock, so a swap lands between two ``plan`` calls: no cycle sees half
of the old planner and half of the new one. The new planner is first fed the recent states
the old one saw, so it plans from a full T_ini window at once.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Protocol

from core.types import ExoState, PlanSegment


class Planner(Protocol):
    """What the planner node drives (see :class:`bridge.planner_node.PlannerBackend`)."""

    source: str
    """The planner's registry name (:func:`core.planners.names`)."""

    def observe(self, state: ExoState) -> None:
        """Takes every received state."""

    def plan(self, state: ExoState) -> PlanSegment | None:
        """Solves from the latest state (None: no plan this cycle; DdpcError on failure)."""


class SwitchingPlanner:
    """Delegates to the current planner; swaps atomically between cycles.

    Args:
        initial: The first planner.
        history: States replayed into a newly swapped-in planner [-] (covers T_ini * dt).
    """

    def __init__(self, initial: Planner, history: int = 4000) -> None:
        self._lock = threading.Lock()
        self._inner = initial
        self._recent: deque[ExoState] = deque(maxlen=history)
        self.swaps = 0
        """Swaps done so far [-]."""

    @property
    def source(self) -> str:
        """The current planner's name."""
        return self._inner.source

    @property
    def current(self) -> Planner:
        """The planner in use."""
        return self._inner

    def observe(self, state: ExoState) -> None:
        with self._lock:
            self._recent.append(state)
            self._inner.observe(state)

    def plan(self, state: ExoState) -> PlanSegment | None:
        with self._lock:
            return self._inner.plan(state)

    def swap(self, planner: Planner) -> None:
        """Installs ``planner`` for the next cycle (warmed up on the recent states)."""
        with self._lock:
            for st in self._recent:
                planner.observe(st)
            self._inner = planner
            self.swaps += 1
