"""Plan segments as the low-level controller receives them from a planner hook."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from core.types import PlanSegment


def with_start(seg: PlanSegment, eta0: np.ndarray, mu0: np.ndarray) -> PlanSegment:
    """The segment with the measured sample it starts from prepended at ``t0 - dt``.

    A plan's first point lies one dt after its last measured sample; without the measured
    point the controller, which replans every 10 ms, would never be inside a fresh segment.
    """
    return replace(seg, t0=seg.t0 - seg.dt, eta=np.vstack([eta0, seg.eta]),
                   mu=np.vstack([mu0, seg.mu]))
