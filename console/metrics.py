"""Session metrics, computed identically live (from the recorder) and from a replayed .rrd.

Pure arithmetic over the logged samples: the recorder feeds each batch it logs to
:meth:`MetricsAccumulator.add_batch`, and :func:`console.replay.recompute_metrics` feeds the
same columns read back from the file, so both give the same numbers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from core.types import Fault

WALKING_CODE = 2
"""Mode code of "walking" in :data:`MODE_CODES`."""
ERR_QUANTUM = 1e-15
"""Resolution of the tracking-error integral [m^2 s]: summed as integers, so the result does
not depend on how the samples were batched (live vs. replay)."""
MODE_CODES = {"idle": 0, "standing": 1, "walking": 2, "stopping": 3, "estop": 4, "fallen": 5}
"""Device mode -> integer logged to Rerun (``state/mode``)."""


@dataclass(frozen=True)
class SessionMetrics:
    """What one session achieved."""

    duration_s: float
    """Device time covered by the samples [s]."""
    samples: int
    """State samples seen [-]."""
    steps: int
    """Stance switches during the session [-]."""
    distance_m: float
    """Forward CoM travel, last minus first sample [m]."""
    walking_s: float
    """Device time spent walking [s]."""
    tracking_error: float
    """Integral of ||eta - eta_ref||^2 over walking time [m^2 s]."""
    falls: int
    """Times the FALL fault was raised [-]."""
    estops: int
    """Times the ESTOP fault was raised [-]."""

    def as_dict(self) -> dict[str, float | int]:
        """Plain dict (for JSON and the status panel)."""
        return asdict(self)


class MetricsAccumulator:
    """Streams batches of samples into :class:`SessionMetrics`."""

    def __init__(self) -> None:
        self._n = 0
        self._t0 = self._t_last = 0  # [ns]
        self._x0 = self._x_last = 0.0
        self._step0 = self._step_last = 0
        self._faults_last = 0
        self._walking_ns = 0
        self._err_q = 0  # integral in units of ERR_QUANTUM: exact, independent of batching
        self._falls = 0
        self._estops = 0

    def add_batch(
        self,
        t: np.ndarray,
        eta: np.ndarray,
        eta_ref: np.ndarray,
        com_x: np.ndarray,
        mode: np.ndarray,
        faults: np.ndarray,
        step_index: np.ndarray,
    ) -> None:
        """Adds samples in time order.

        Args:
            t: (n,) device time [s].
            eta: (n, 6) CoM relative to the feet [m].
            eta_ref: (n, 6) planned eta at the same times [m] (NaN where no plan).
            com_x: (n,) world CoM x [m].
            mode: (n,) mode codes (:data:`MODE_CODES`).
            faults: (n,) fault bit masks.
            step_index: (n,) stance switch counters.
        """
        n = len(t)
        if n == 0:
            return
        ns = np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)
        if self._n == 0:
            self._t0, self._x0, self._step0 = int(ns[0]), float(com_x[0]), int(step_index[0])
            self._t_last, self._faults_last = int(ns[0]), int(faults[0])
        dt_ns = np.diff(np.concatenate([[self._t_last], ns]))
        walking = mode == WALKING_CODE
        self._walking_ns += int(np.sum(dt_ns[walking]))
        sq = np.sum((eta - eta_ref) ** 2, axis=1)
        use = walking & np.isfinite(sq)
        terms = sq[use] * (dt_ns[use] * 1e-9) / ERR_QUANTUM
        self._err_q += int(np.sum(np.round(terms).astype(np.int64)))
        ff = np.concatenate([[self._faults_last], faults.astype(np.int64)])
        self._falls += _rising(ff, Fault.FALL)
        self._estops += _rising(ff, Fault.ESTOP)
        self._n += n
        self._t_last, self._x_last = int(ns[-1]), float(com_x[-1])
        self._step_last, self._faults_last = int(step_index[-1]), int(faults[-1])

    def result(self) -> SessionMetrics:
        """Metrics of everything added so far."""
        return SessionMetrics(
            duration_s=(self._t_last - self._t0) * 1e-9,
            samples=self._n,
            steps=self._step_last - self._step0,
            distance_m=self._x_last - self._x0,
            walking_s=self._walking_ns * 1e-9,
            tracking_error=self._err_q * ERR_QUANTUM,
            falls=self._falls,
            estops=self._estops,
        )


def _rising(bits: np.ndarray, mask: int) -> int:
    on = (bits & mask) != 0
    return int(np.count_nonzero(on[1:] & ~on[:-1]))
