"""The LIP-MPC baseline hook: the same references and interface as the DDPC hook.

Called at 100 Hz with the latest :class:`core.types.ExoState`; returns a
:class:`core.types.PlanSegment` or ``None`` (a failed QP: the controller keeps its last plan,
then its nominal gait). The LIP state is the CoM relative to the stance foot and a lightly
low-passed difference of the measured CoM.
"""

from __future__ import annotations

import time

import numpy as np

from core.lip_frame import frame_from_swing
from core.lip_mpc import LIPMPC, AnchorFrame, LIPConfig, lip_state_from
from core.planner_stats import PlannerStats
from core.polygon import SoleGeometry
from core.reference import PERIODIC_FROM_STEP, GaitReference, ddpc_reference
from core.segments import with_start
from core.types import ExoState, PlanSegment
from core.walk_steps import WALKING, WalkSteps


class LipHook:
    """LIP-MPC baseline hook: the same references and interface as DDPC.

    Args:
        gait: The nominal step.
        config: LIP-MPC settings (paper: z 0.8 m, dt 0.01 s, N 300).
        sole: Sole and CoP margin.
        active_from_step: As for :class:`DdpcHook` [-].
    """

    source = "lip"

    def __init__(self, gait: GaitReference, config: LIPConfig | None = None,
                 sole: SoleGeometry | None = None,
                 active_from_step: int = PERIODIC_FROM_STEP):
        self.gait, self.cfg = gait, config or LIPConfig()
        self.active_from_step = active_from_step
        self.mpc = LIPMPC(self.cfg)
        self.half = (sole or SoleGeometry()).half_extent
        self._prev: tuple[float, np.ndarray] | None = None
        self._vel = np.zeros(2)
        self.seq = 0
        self.stats = PlannerStats()
        self._steps = WalkSteps()
        """Step counts within the current walk (a device's step_index counts from its start)."""

    def _velocity(self, s: ExoState) -> np.ndarray:
        if self._prev is not None and s.t > self._prev[0]:
            raw = (s.com[:2] - self._prev[1]) / (s.t - self._prev[0])
            self._vel += 0.5 * (raw - self._vel)  # light low-pass of the difference
        self._prev = (s.t, s.com[:2].copy())
        return self._vel

    def frame(self, stance: int, swing: np.ndarray, stances: np.ndarray) -> AnchorFrame:
        """Feet along the horizon, the current stance sole at the origin: a new stance foot
        lands where the last swing target was (:func:`core.lip_frame.frame_from_swing`)."""
        return frame_from_swing(stances, swing)

    def __call__(self, s: ExoState) -> PlanSegment | None:
        c0 = time.perf_counter()
        vel = self._velocity(s)
        self._steps.update(s)
        if s.mode != WALKING or self._steps.of(s) < self.active_from_step:
            return None
        cfg = self.cfg
        ref = ddpc_reference(self.gait, s.stance, s.phase, cfg.dt, cfg.N)
        frame = self.frame(s.stance, ref.swing, ref.stance)
        res = self.mpc.plan(lip_state_from(s, vel), frame, ref.r_eta, ref.r_mu, self.half,
                            stamp=s.t)
        self.stats.record(res, time.perf_counter() - c0)
        if not res.ok:
            return None
        self.seq += 1
        return with_start(res.to_segment(s.t + cfg.dt, self.seq, s.stance), s.eta, s.mu)

    def observe(self, s: ExoState) -> None:
        """Every control tick: only the walk's start is noted (the LIP state is read when
        planning)."""
        self._steps.update(s)

    def close(self) -> None:
        """Nothing runs in the background."""
