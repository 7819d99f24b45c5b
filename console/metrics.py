"""Session metrics from the lean recording's rows, identical live and in replay.

Pure arithmetic over :class:`console.lean.Rows` and :class:`console.lean.Footholds`: the
recorder feeds every batch it logs to :meth:`MetricsAccumulator.add`, and
:mod:`console.replay` feeds the same rows read back from the file, so both give the same
numbers. Every sum is taken in integer quanta (ns, 1e-15 m^2 s, 1e-12 m s, 1e-9 m) so the
result does not depend on how the rows were split into batches.

Time between two rows is attributed to the earlier row (the rows hold every change of mode,
stance, step and faults, so the earlier row's flags held over the whole interval).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from console.lean import MODE_CODES, Footholds, Rows
from core.types import Fault

WALKING = (MODE_CODES["walking"], MODE_CODES["stopping"])
"""Mode codes counted as walking time (stepping, the last step to a stand included)."""
UP = (MODE_CODES["standing"], *WALKING, MODE_CODES["estop"])
"""Mode codes counted as up-time: the user stands or walks under the device's control."""
ERR_QUANTUM = 1e-15
"""Resolution of the tracking-error integral [m^2 s]."""
COP_QUANTUM = 1e-12
"""Resolution of the CoP offset integral [m s]."""
DIST_QUANTUM = 1e-9
"""Resolution of the distance walked [m]."""
FAULT_BITS = dict(
    sorted(
        ((k, v) for k, v in vars(Fault).items() if k.isupper() and isinstance(v, int)),
        key=lambda kv: kv[1],
    )
)
"""Fault name -> bit (:class:`core.types.Fault`)."""


@dataclass(frozen=True)
class SessionMetrics:
    """What one session achieved (every figure from the recorded rows)."""

    duration_s: float
    """Session time covered by the rows [s]."""
    rows: int
    """Recorded rows [-]."""
    steps: int
    """Stance switches [-]."""
    walking_s: float
    """Time walking or stepping to a stand [s]."""
    uptime_s: float
    """Time standing or walking under control (not idle, not fallen) [s]."""
    distance_m: float
    """Distance walked: path of the midpoint of the soles between footholds while walking [m]."""
    mean_speed_mps: float
    """distance_m / walking_s (0 without walking) [m/s]."""
    falls: int
    """Times the FALL fault was raised [-]."""
    estops: int
    """Times the ESTOP fault was raised [-]."""
    faults: dict[str, int]
    """Fault name -> times raised (every fault, FALL and ESTOP included) [-]."""
    cop_offset_x_m: float | None
    """Mean CoP x relative to the stance sole centre while walking [m] (None: no walking)."""
    cop_offset_y_m: float | None
    """Mean CoP y relative to the stance sole centre while walking [m] (None: no walking)."""
    tracking_error: float
    """Integral of ||eta - eta_ref||^2 over walking time where a plan covers it [m^2 s]."""
    walk_start_s: float | None
    """Session time of the first walking row [s] (None: never walked)."""
    walking_by_config: dict[int, float] = field(default_factory=dict)
    """Planner configuration code -> walking time under it [s]."""

    def as_dict(self) -> dict:
        """Plain dict (for JSON and the status panel); NaN becomes None."""
        d = asdict(self)
        d["walking_by_config"] = {str(k): v for k, v in self.walking_by_config.items()}
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in d.items()}  # fmt: skip


class MetricsAccumulator:
    """Streams rows and footholds (each in time order) into :class:`SessionMetrics`."""

    def __init__(self) -> None:
        self._n = 0
        self._t0 = 0
        self._prev: Rows | None = None  # the newest row added
        self._walking_ns = self._up_ns = 0
        self._err_q = self._cop_x_q = self._cop_y_q = 0
        self._steps = 0
        self._fault_counts = dict.fromkeys(FAULT_BITS, 0)
        self._by_config: dict[int, int] = {}
        self._walk_start: int | None = None
        self._dist_q = 0
        self._hold: tuple[np.ndarray, int, int] | None = None  # last foothold: feet, mode, epoch

    def add(self, rows: Rows) -> None:
        """Adds rows that follow every row added so far."""
        n = len(rows)
        if n == 0:
            return
        t = rows.t_ns
        if self._prev is None:
            self._t0 = int(t[0])
        p = self._prev if self._prev is not None else _row(rows, 0)
        # each interval (t[i-1], t[i]] is attributed to row i-1 ("_a": the earlier rows)
        t_a = np.concatenate([p.t_ns, t[:-1]])
        eta_a, ref_a = np.vstack([p.eta, rows.eta[:-1]]), np.vstack([p.ref, rows.ref[:-1]])
        mu_a, flags_a = np.vstack([p.mu, rows.mu[:-1]]), np.vstack([p.flags, rows.flags[:-1]])
        dt = t - t_a
        mode = flags_a[:, 0]
        walking = _among(mode, WALKING)
        self._walking_ns += int(dt[walking].sum())
        self._up_ns += int(dt[_among(mode, UP)].sum())
        d = eta_a - ref_a
        sq = d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2 + d[:, 3] ** 2 + d[:, 4] ** 2 \
            + d[:, 5] ** 2  # fmt: skip  (fixed order: independent of the array's layout)
        use = walking & np.isfinite(sq)
        self._err_q += _quanta(sq[use] * dt[use] * 1e-9, ERR_QUANTUM)
        right = flags_a[:, 1] == 1
        cop_x = np.where(right, mu_a[:, 2], mu_a[:, 0])
        cop_y = np.where(right, mu_a[:, 3], mu_a[:, 1])
        self._cop_x_q += _quanta(cop_x[walking] * dt[walking] * 1e-9, COP_QUANTUM)
        self._cop_y_q += _quanta(cop_y[walking] * dt[walking] * 1e-9, COP_QUANTUM)
        for code in np.unique(flags_a[walking, 4]):
            sel = walking & (flags_a[:, 4] == code)
            self._by_config[int(code)] = self._by_config.get(int(code), 0) + int(dt[sel].sum())
        flags_b = np.vstack([p.flags, rows.flags])
        self._steps += int(np.clip(np.diff(flags_b[:, 2]), 0, None).sum())
        for name, bit in FAULT_BITS.items():
            on = (flags_b[:, 3] & bit) != 0
            self._fault_counts[name] += int(np.count_nonzero(on[1:] & ~on[:-1]))
        if self._walk_start is None:
            w = np.flatnonzero(_among(rows.flags[:, 0], WALKING))
            if len(w):
                self._walk_start = int(t[w[0]])
        self._n += n
        self._prev = _row(rows, n - 1)

    def add_footholds(self, h: Footholds) -> None:
        """Adds footholds that follow every foothold added so far."""
        for i in range(len(h)):
            mid = 0.5 * (h.feet[i, :2] + h.feet[i, 3:5])
            mode, epoch = int(h.mode[i]), int(h.epoch[i])
            if self._hold is not None:
                p_mid, p_mode, p_epoch = self._hold
                if p_mode in WALKING and p_epoch == epoch:
                    self._dist_q += _quanta(np.array([np.hypot(*(mid - p_mid))]), DIST_QUANTUM)
            self._hold = (mid, mode, epoch)

    def result(self) -> SessionMetrics:
        """Metrics of everything added so far."""
        walking = self._walking_ns * 1e-9
        dist = self._dist_q * DIST_QUANTUM
        cop_x = self._cop_x_q * COP_QUANTUM / walking if walking > 0 else None
        cop_y = self._cop_y_q * COP_QUANTUM / walking if walking > 0 else None
        t_last = int(self._prev.t_ns[0]) if self._prev is not None else self._t0
        return SessionMetrics(
            duration_s=(t_last - self._t0) * 1e-9,
            rows=self._n,
            steps=self._steps,
            walking_s=walking,
            uptime_s=self._up_ns * 1e-9,
            distance_m=dist,
            mean_speed_mps=dist / walking if walking > 0 else 0.0,
            falls=self._fault_counts["FALL"],
            estops=self._fault_counts["ESTOP"],
            faults=dict(self._fault_counts),
            cop_offset_x_m=cop_x,
            cop_offset_y_m=cop_y,
            tracking_error=self._err_q * ERR_QUANTUM,
            walk_start_s=None if self._walk_start is None else self._walk_start * 1e-9,
            walking_by_config={k: v * 1e-9 for k, v in sorted(self._by_config.items())},
        )


def _among(codes: np.ndarray, allowed: tuple[int, ...]) -> np.ndarray:
    """Mask of ``codes`` in ``allowed`` (np.isin costs more for a handful of values)."""
    out = codes == allowed[0]
    for c in allowed[1:]:
        out |= codes == c
    return out


def _row(rows: Rows, i: int) -> Rows:
    """Row ``i`` as a one-row :class:`Rows` (copied: the batch may be reused)."""
    sl = slice(i, i + 1)
    return Rows(rows.t_ns[sl].copy(), rows.eta[sl].copy(), rows.ref[sl].copy(),
                rows.mu[sl].copy(), rows.flags[sl].copy())  # fmt: skip


def _quanta(terms: np.ndarray, quantum: float) -> int:
    """Sum of ``terms`` in integer units of ``quantum`` (each term rounded on its own)."""
    return int(np.round(terms / quantum).astype(np.int64).sum())
