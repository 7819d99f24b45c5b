"""Live plots of CoM and CoP relative to both feet (uPlot in the page)."""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as up

from core.types import ExoState

WINDOW_S = 6.0
"""Time span shown [s]."""
RATE_HZ = 50.0
"""Plot sample rate (states are decimated to it) [Hz]."""

_COLORS = ("#d9482b", "#2b6cd9", "#e39b1a", "#2ba36b", "#8a3fd1", "#666666")


class LivePlots:
    """Two uPlot charts (CoM rel. feet, CoP rel. feet) over a sliding window."""

    def __init__(self, gui: viser.GuiApi) -> None:
        n = int(WINDOW_S * RATE_HZ)
        self._t = np.zeros(0)
        self._com = np.zeros((0, 4))
        self._cop = np.zeros((0, 4))
        self._n = n
        self._next_t = -np.inf
        x_scale = {"x": up.Scale(time=False, auto=True)}
        labels_com = ("CoM x rel. L", "CoM y rel. L", "CoM x rel. R", "CoM y rel. R")
        labels_cop = ("CoP x rel. L", "CoP y rel. L", "CoP x rel. R", "CoP y rel. R")
        self.com_plot = gui.add_uplot(
            data=self._data(self._com), series=self._series(labels_com),
            title="CoM relative to left / right foot [m]", scales=x_scale, aspect=1.6,
        )  # fmt: skip
        self.cop_plot = gui.add_uplot(
            data=self._data(self._cop), series=self._series(labels_cop),
            title="CoP relative to left / right foot [m]", scales=x_scale, aspect=1.6,
        )  # fmt: skip

    @staticmethod
    def _series(labels: tuple[str, ...]) -> tuple[up.Series, ...]:
        head = up.Series(label="t [s]")
        return (
            head,
            *tuple(
                up.Series(label=lab, stroke=_COLORS[i], width=1.5) for i, lab in enumerate(labels)
            ),
        )

    def _data(self, y: np.ndarray) -> tuple[np.ndarray, ...]:
        t = self._t if len(self._t) else np.zeros(1)
        yy = y if len(y) else np.zeros((1, 4))
        return (t, *(yy[:, i] for i in range(4)))

    def add(self, states: tuple[ExoState, ...] | list[ExoState]) -> None:
        """Appends states (decimated to :data:`RATE_HZ`)."""
        keep = []
        for st in states:
            if st.t >= self._next_t or st.t < self._next_t - 1.0:  # time reset: restart
                keep.append(st)
                self._next_t = st.t + 1.0 / RATE_HZ
        if not keep:
            return
        t = np.array([s.t for s in keep])
        com = np.array([[s.eta[0], s.eta[1], s.eta[3], s.eta[4]] for s in keep])
        cop = np.array([s.mu for s in keep])
        self._t = np.concatenate([self._t, t])[-self._n :]
        self._com = np.concatenate([self._com, com])[-self._n :]
        self._cop = np.concatenate([self._cop, cop])[-self._n :]

    def flush(self) -> None:
        """Sends the current window to every client."""
        self.com_plot.data = self._data(self._com)
        self.cop_plot.data = self._data(self._cop)
