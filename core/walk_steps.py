"""Touchdowns since the current walk began, read from the device's state stream.

A device's ``ExoState.step_index`` counts touchdowns since the device started, not since the
walk did: in the console the device has walked its collection walks (24 steps) before a DDPC
walk begins. Planners that wait for the periodic gait (``core.reference.PERIODIC_FROM_STEP``)
or keep a past window of the walk need the count within the walk; read from the absolute
index, the console's DDPC planned from the first step of its walk (the non-periodic start G
was never fitted on) and the device fell 1.1 s into it.
"""

from __future__ import annotations

from core.types import ExoState

WALKING = "walking"
"""The mode in which a walk's steps count (``ExoState.mode``)."""


class WalkSteps:
    """The walk-relative step index of each state.

    A walk begins at a state in ``walking`` after a state in any other mode (a start from
    idle or standing, after a stop, an E-STOP or a reset). A stream that is walking from its
    first state (an in-process walk, a planner started mid-walk) counts from step 0 of the
    device, as before: no transition, no offset. Planners plan only in ``walking`` (the
    device takes no plan in another mode; the planner node sends a nominal segment then).
    """

    def __init__(self) -> None:
        self._step0 = 0
        self._mode: str | None = None

    def update(self, s: ExoState) -> bool:
        """Takes a state (idempotent for the same state); returns whether it began a walk."""
        began = s.mode == WALKING and self._mode is not None and self._mode != WALKING
        if began:
            self._step0 = s.step_index
        self._mode = s.mode
        return began

    def of(self, s: ExoState) -> int:
        """Touchdowns of ``s``'s walk before ``s`` [-] (after :meth:`update` with ``s``)."""
        return s.step_index - self._step0
