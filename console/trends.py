"""A user's sessions over time: the trend series (for the page) and a PNG (for the CLI)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

TRENDS = (
    ("steps", "steps [-]", 1.0),
    ("walking_s", "walking time [min]", 1 / 60),
    ("mean_speed_mps", "mean speed [m/s]", 1.0),
    ("cop_offset_x_m", "stance CoP offset x [mm]", 1e3),
    ("cop_offset_y_m", "stance CoP offset y [mm]", 1e3),
)
"""History field, label with its unit, scale from the stored unit."""


@dataclass(frozen=True)
class Trends:
    """The trend series of one user's history, one value per session (NaN where unknown)."""

    sessions: tuple[str, ...]
    """Session ids, oldest first."""
    started: tuple[str, ...]
    """Their start times (ISO 8601)."""
    series: dict[str, np.ndarray]
    """Label -> values (scaled to the label's unit)."""


def trends(entries: list[dict]) -> Trends:
    """The trend series of history entries (:class:`store.history.SessionHistory`)."""
    def val(e: dict, key: str, scale: float) -> float:
        v = e.get(key)
        return float(v) * scale if isinstance(v, int | float) else float("nan")

    return Trends(
        sessions=tuple(str(e.get("session", "?")) for e in entries),
        started=tuple(str(e.get("started", "")) for e in entries),
        series={label: np.array([val(e, k, s) for e in entries]) for k, label, s in TRENDS},
    )


def plot_png(t: Trends, user: str, path: Path) -> Path:
    """Saves the trends as one PNG (a panel per series against the session number)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(t.series)
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.7 * n + 0.6), sharex=True)
    x = np.arange(1, len(t.sessions) + 1)
    for ax, (label, y) in zip(np.atleast_1d(axes), t.series.items(), strict=True):
        ax.plot(x, y, "o-", color="#2b6cd9", lw=1.5, ms=4)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("session (oldest first)")
    np.atleast_1d(axes)[-1].set_xticks(x)
    fig.suptitle(f"{user}: {len(x)} session(s)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
