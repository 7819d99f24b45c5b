"""Live plots of CoM and CoP relative to both feet, with the planned reference (uPlot).

States are kept at :data:`RATE_HZ` for the longest window; each flush sends the chosen
window decimated to at most :data:`MAX_POINTS` points, so a long window costs no more
traffic than a short one. The reference is the newest plan's CoM (CoP) at each sample's
time, from the plans the planner published (none for the nominal controller, whose segments
carry no plan of their own). *Pause* freezes what the page shows; recording goes on.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as up

from core.types import ExoState, PlanSegment

WINDOWS_S = ("6", "20", "60")
"""Time spans the operator can pick [s]."""
RATE_HZ = 50.0
"""Plot sample rate (states are decimated to it) [Hz]."""
MAX_POINTS = 400
"""Points per series sent per flush [-]."""
_COLORS = ("#d9482b", "#2b6cd9", "#e39b1a", "#2ba36b")
_COM_COLS = (0, 1, 3, 4)  # x, y rel. L; x, y rel. R (z is planned but not tracked)


class LivePlots:
    """Two uPlot charts (CoM rel. feet, CoP rel. feet), measured and planned."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self._cap = int(float(WINDOWS_S[-1]) * RATE_HZ)
        # (t, y) in one attribute: a reader on another thread never pairs a new t with an old y
        self._ty = (np.zeros(0), np.zeros((0, 16)))  # y: com(4) com_ref(4) cop(4) cop_ref(4)
        self._next_t = -np.inf
        self._plan: PlanSegment | None = None
        self.window = gui.add_dropdown("Plot window [s]", WINDOWS_S, initial_value=WINDOWS_S[0])
        self.paused = gui.add_checkbox("Pause plots", False)
        x_scale = {"x": up.Scale(time=False, auto=True)}
        com = ("CoM x rel. L", "CoM y rel. L", "CoM x rel. R", "CoM y rel. R")
        cop = ("CoP x rel. L", "CoP y rel. L", "CoP x rel. R", "CoP y rel. R")
        self.com_plot = gui.add_uplot(
            data=self._data(0), series=self._series(com),
            title="CoM relative to left / right foot [m] (dashed: plan)", scales=x_scale,
            aspect=1.6,
        )  # fmt: skip
        self.cop_plot = gui.add_uplot(
            data=self._data(8), series=self._series(cop),
            title="CoP relative to left / right foot [m] (dashed: plan)", scales=x_scale,
            aspect=1.6,
        )  # fmt: skip

    @staticmethod
    def _series(labels: tuple[str, ...]) -> tuple[up.Series, ...]:
        head = up.Series(label="t [s]")
        meas = tuple(
            up.Series(label=lab, stroke=_COLORS[i], width=1.5) for i, lab in enumerate(labels)
        )
        ref = tuple(
            up.Series(label=f"plan {lab}", stroke=_COLORS[i], width=1.0, dash=(6.0, 4.0))
            for i, lab in enumerate(labels)
        )
        return (head, *meas, *ref)

    def _data(self, col0: int) -> tuple[np.ndarray, ...]:
        span = float(self.window.value) if hasattr(self, "window") else float(WINDOWS_S[0])
        t, y = self._ty
        if len(t):
            keep = t >= t[-1] - span
            t, y = t[keep], y[keep]
            step = max(1, int(np.ceil(len(t) / MAX_POINTS)))
            t, y = t[::step], y[::step]
        if not len(t):
            t, y = np.zeros(1), np.full((1, 16), np.nan)
        return (t, *(y[:, col0 + i] for i in range(8)))

    def _reference(self, st: ExoState, plans: list[PlanSegment]) -> np.ndarray:
        while plans and plans[0].stamp <= st.t:
            self._plan = plans.pop(0)
        p = self._plan
        if p is None or p.source == "nominal" or not p.covers(st.t):
            return np.full(8, np.nan)
        eta, mu = p.sample(st.t)
        return np.concatenate([np.asarray(eta)[list(_COM_COLS)], np.asarray(mu)])

    def add(self, states: tuple[ExoState, ...], plans: tuple[PlanSegment, ...] = ()) -> None:
        """Appends states (decimated to :data:`RATE_HZ`) with the plan in force at each."""
        pending = sorted(plans, key=lambda p: p.stamp)
        rows, ts = [], []
        for st in states:
            if st.t >= self._next_t or st.t < self._next_t - 1.0:  # time reset: restart
                self._next_t = st.t + 1.0 / RATE_HZ
                ref = self._reference(st, pending)
                com = st.eta[list(_COM_COLS)]
                rows.append(np.concatenate([com, ref[:4], st.mu, ref[4:]]))
                ts.append(st.t)
            elif pending:
                self._reference(st, pending)
        if pending:
            self._plan = pending[-1]
        if not rows:
            return
        t, y = self._ty
        self._ty = (np.concatenate([t, ts])[-self._cap :],
                    np.concatenate([y, np.array(rows)])[-self._cap :])  # fmt: skip

    def flush(self) -> None:
        """Sends the chosen window to every client (nothing while paused)."""
        if self.paused.value:
            return
        self.com_plot.data = self._data(0)
        self.cop_plot.data = self._data(8)
