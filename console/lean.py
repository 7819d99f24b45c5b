"""What of the 1 kHz state stream a session keeps: the lean recording's rows, pure arithmetic.

The device reports 1000 states a second; the eye needs far fewer, and the session metrics only
need the CoM/CoP on the planner's own grid plus the exact instants of every discrete change.
:class:`Reducer` turns each drained batch of states into:

- *rows* (:class:`Rows`): the first sample of every :data:`~layouts.paths.ROW_PERIOD_S` slot of
  the session clock, plus every sample whose mode, stance, step, faults or planner
  configuration differs from the sample before it (so walking time, steps, falls and e-stops
  are exact to the tick);
- *footholds* (:class:`Footholds`): both sole centres at the first sample, at every stance
  switch, mode change and device restart (the distance walked is the path of their midpoint);
- *view rows* (:class:`ViewRows`): joints and the 3D scene on a coarser grid, for the eye only.

It also keeps the session clock monotonic: a device that restarts its clock (a profile change
rebuilds the simulator at t = 0) gets an offset, and its *epoch* counts up.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from core.types import ExoState, PlanSegment
from layouts import paths as ep

MODE_CODES = {"idle": 0, "standing": 1, "walking": 2, "stopping": 3, "estop": 4, "fallen": 5}
"""Device mode -> integer code of the recording (``state/flags`` column 0)."""
MODE_NAMES = {v: k for k, v in MODE_CODES.items()}
"""Code -> mode."""
RESTART_GAP_NS = 1_000_000
"""Session time between the last sample before a device restart and the first after [ns]."""
_PLANNED = ("standing", "walking", "stopping")
"""Modes in which the 3D scene draws the planned CoM path."""
_PENDING_PLANS = 64
"""Plans stamped after the newest state kept for the next batch (bounded) [-]."""


def to_ns(t: float) -> int:
    """Device time [s] -> integer nanoseconds, the resolution Rerun stores."""
    return round(t * 1e9)


@dataclass(frozen=True)
class Rows:
    """Row streams: one entry per kept sample (see the module docstring)."""

    t_ns: np.ndarray
    """(n,) session time [ns]."""
    eta: np.ndarray
    """(n, 6) CoM relative to the left and right foot [m]."""
    ref: np.ndarray
    """(n, 6) planned eta at the same device time [m] (NaN where no plan covers it)."""
    mu: np.ndarray
    """(n, 4) CoP relative to the left and right foot [m]."""
    flags: np.ndarray
    """(n, 5) int64: mode code, stance, step index, fault bits, config code."""

    def __len__(self) -> int:
        return len(self.t_ns)

    @staticmethod
    def empty() -> Rows:
        """No rows."""
        z = np.zeros
        return Rows(z(0, np.int64), z((0, 6)), z((0, 6)), z((0, 4)), z((0, 5), np.int64))


@dataclass(frozen=True)
class Footholds:
    """Sole positions at the instants the distance walked is measured between."""

    t_ns: np.ndarray
    """(k,) session time [ns]."""
    feet: np.ndarray
    """(k, 6) left then right sole centre in the world [m]."""
    mode: np.ndarray
    """(k,) mode code at that instant."""
    epoch: np.ndarray
    """(k,) device epoch (restarts so far) [-]."""

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class ViewRows:
    """What only the eye uses, on the view grid."""

    t_ns: np.ndarray
    """(m,) session time [ns]."""
    q: np.ndarray
    """(m, 12) joint positions [rad]."""
    com: np.ndarray
    """(m, 3) CoM in the world [m]."""
    cop: np.ndarray
    """(m, 3) CoP on the ground [m]."""
    feet: np.ndarray
    """(m, 2, 3) sole centres [m]."""
    plans: list[np.ndarray | None]
    """Planned CoM path in the world per row ((N, 3) [m]), None without a plan."""

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass(frozen=True)
class Lean:
    """One batch, reduced."""

    rows: Rows
    """The row streams."""
    footholds: Footholds
    """The footholds."""
    view: ViewRows
    """The view rows."""
    restarts: list[tuple[int, str]] = field(default_factory=list)
    """(session time [ns], text) of every device clock restart in the batch."""


def _first_of_slot(slot: np.ndarray, prev: int | None) -> np.ndarray:
    """Mask of the samples that open a new grid slot (the first ever opens one)."""
    before = np.empty_like(slot)
    before[0] = slot[0] - 1 if prev is None else prev
    before[1:] = slot[:-1]
    return slot != before


class Reducer:
    """Reduces batches of states in order; one per session (not thread-safe)."""

    def __init__(
        self, row_period_s: float = ep.ROW_PERIOD_S, view_period_s: float = ep.VIEW_PERIOD_S
    ) -> None:
        self._row_ns = to_ns(row_period_s)
        self._view_ns = to_ns(view_period_s)
        self._offset_ns = 0
        self._last_ns: int | None = None
        self._epoch = 0
        self._prev_flags: np.ndarray | None = None
        self._plan: PlanSegment | None = None
        self._pending: deque[PlanSegment] = deque(maxlen=_PENDING_PLANS)
        self._tail: tuple[ExoState, int, int, bool, bool] | None = None  # last sample, not kept

    @property
    def last_ns(self) -> int:
        """Session time of the newest sample [ns] (0 before the first)."""
        return self._last_ns or 0

    def _session_ns(self, states: list[ExoState]) -> tuple[np.ndarray, np.ndarray, list]:
        """Monotonic session times, the epoch of each sample and the restart notes."""
        t = np.array([s.t for s in states], dtype=float)
        ns = np.round(t * 1e9).astype(np.int64) + self._offset_ns  # as to_ns, vectorized
        epoch = np.full(len(ns), self._epoch, dtype=np.int64)
        notes: list[tuple[int, str]] = []
        prev = self._last_ns
        if prev is not None and ns[0] > prev and np.all(np.diff(ns) > 0):
            return ns, epoch, notes
        for i in range(len(ns)):
            if prev is not None and ns[i] <= prev:
                shift = prev - int(ns[i]) + RESTART_GAP_NS
                self._offset_ns += shift
                self._epoch += 1
                ns[i:] += shift
                epoch[i:] = self._epoch
                notes.append((prev, f"device clock restarted at t={states[i].t:.3f} s: session "
                              f"time goes on (offset {self._offset_ns / 1e9:.3f} s)"))  # fmt: skip
            prev = int(ns[i])
        return ns, epoch, notes

    def _refs(
        self, states: list[ExoState], idx: np.ndarray, plans: list[PlanSegment]
    ) -> np.ndarray:
        """Planned eta at the kept samples' device times from the newest plan stamped before."""
        self._pending.extend(sorted(plans, key=lambda p: p.stamp))
        ref = np.full((len(idx), 6), np.nan)
        for k, i in enumerate(idx):
            t = states[i].t
            while self._pending and self._pending[0].stamp <= t:
                self._plan = self._pending.popleft()
            if self._plan is not None and self._plan.covers(t):
                ref[k] = self._plan.sample(t)[0]
        return ref

    def reduce(self, states: list[ExoState], plans: list[PlanSegment], config: int) -> Lean:
        """Reduces a batch of states (oldest first), the plans received with it and the code of
        the planner configuration in force (see :class:`console.recorder.Recorder`)."""
        if not states:
            self._pending.extend(sorted(plans, key=lambda p: p.stamp))
            return self._empty()
        epoch0 = self._epoch
        ns, epoch, notes = self._session_ns(states)
        codes = MODE_CODES
        flags = np.array([(codes.get(s.mode, 0), s.stance, s.step_index, s.faults, config)
                          for s in states], dtype=np.int64)  # fmt: skip
        first = self._last_ns is None
        prev_slot = None if first else self.last_ns // self._row_ns
        prev_view = None if first else self.last_ns // self._view_ns
        before = np.empty_like(flags)
        before[0] = flags[0] if self._prev_flags is None else self._prev_flags
        before[1:] = flags[:-1]
        changed = np.any(flags != before, axis=1)
        restart = epoch != np.concatenate([[epoch0], epoch[:-1]])
        keep = _first_of_slot(ns // self._row_ns, prev_slot) | changed | restart
        hold = (flags[:, 0] != before[:, 0]) | (flags[:, 2] != before[:, 2]) | restart
        if first:
            keep[0] = hold[0] = True
        view = _first_of_slot(ns // self._view_ns, prev_view)
        idx, hidx, vidx = np.flatnonzero(keep), np.flatnonzero(hold), np.flatnonzero(view)
        rows = Rows(
            t_ns=ns[idx],
            eta=np.array([states[i].eta for i in idx], dtype=float).reshape(-1, 6),
            ref=self._refs(states, idx, plans),
            mu=np.array([states[i].mu for i in idx], dtype=float).reshape(-1, 4),
            flags=flags[idx],
        )
        holds = Footholds(
            t_ns=ns[hidx],
            feet=np.array(
                [np.r_[states[i].foot_l, states[i].foot_r] for i in hidx], dtype=float
            ).reshape(-1, 6),
            mode=flags[hidx, 0],
            epoch=epoch[hidx],
        )
        self._last_ns, self._prev_flags = int(ns[-1]), flags[-1].copy()
        self._tail = (states[-1], int(ns[-1]), int(epoch[-1]), bool(keep[-1]), bool(hold[-1]))
        return Lean(rows, holds, self._view_rows(states, ns, vidx), notes)

    def finish(self) -> Lean:
        """The session's last sample as a row and a foothold (unless it is one already), so
        the metrics cover the whole session; call once, after the last :meth:`reduce`."""
        out = self._empty()
        if self._tail is None or self._prev_flags is None:
            return out
        st, ns, epoch, kept, held = self._tail
        t = np.array([ns], dtype=np.int64)
        flags = self._prev_flags[None].copy()
        rows = out.rows if kept else Rows(
            t, np.asarray(st.eta, float)[None], self._refs([st], np.array([0]), []),
            np.asarray(st.mu, float)[None], flags)  # fmt: skip
        holds = out.footholds if held else Footholds(
            t, np.r_[st.foot_l, st.foot_r][None].astype(float), flags[:, 0],
            np.array([epoch], dtype=np.int64))  # fmt: skip
        self._tail = None
        return Lean(rows, holds, out.view)

    def _view_rows(self, states: list[ExoState], ns: np.ndarray, vidx: np.ndarray) -> ViewRows:
        sel = [states[i] for i in vidx]
        plan = self._plan
        paths: list[np.ndarray | None] = [
            s.foot_l[None, :] + plan.eta[:, :3]
            if plan is not None and s.mode in _PLANNED and plan.t_end >= s.t
            else None  # a fallen or stopped device, or a stale plan: no path floating in the air
            for s in sel
        ]
        return ViewRows(
            t_ns=ns[vidx],
            q=np.array([s.q for s in sel], dtype=float).reshape(-1, 12),
            com=np.array([s.com for s in sel], dtype=float).reshape(-1, 3),
            cop=np.array([[s.cop[0], s.cop[1], 0.0] for s in sel], dtype=float).reshape(-1, 3),
            feet=np.array([[s.foot_l, s.foot_r] for s in sel], dtype=float).reshape(-1, 2, 3),
            plans=paths,
        )

    @staticmethod
    def _empty() -> Lean:
        z = np.zeros
        return Lean(
            Rows.empty(),
            Footholds(z(0, np.int64), z((0, 6)), z(0, np.int64), z(0, np.int64)),
            ViewRows(z(0, np.int64), z((0, 12)), z((0, 3)), z((0, 3)), z((0, 2, 3)), []),
        )
