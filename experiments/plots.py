"""PNG figures shaped like the paper's Fig. 6 (matplotlib, Agg backend, no display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after use("Agg")

from core import planners

VARIANT_COLORS = {"ddpc G": "tab:orange", "ddpc G^w": "tab:red", "ddpc online": "tab:orange"}
"""Colours of the DDPC variants of the payload and push experiments."""


def colour_of(name: str) -> str | None:
    """A series' colour: a controller's from the planner registry (as in the paper, nominal
    blue, DDPC orange), a variant's from :data:`VARIANT_COLORS` (None: matplotlib's)."""
    if name in VARIANT_COLORS:
        return VARIANT_COLORS[name]
    return planners.kind(name).colour if planners.known(name) else None


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


def errorbar_lines(path: Path, series: dict[str, tuple[list, list, list]], xlabel: str,
                   ylabel: str, title: str, diagonal: bool = False, ylim=None) -> Path:
    """Mean +- std against x, one line per series: {name: (x, mean, std)}."""
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    for i, (name, (x, m, s)) in enumerate(series.items()):
        dx = 0.0006 * (i - (len(series) - 1) / 2) * (max(x) - min(x) if len(x) > 1 else 1)
        ax.errorbar([v + dx for v in x], m, yerr=s, marker="o", ms=4, capsize=3, label=name,
                    color=colour_of(name))
    if diagonal:
        lo = min(min(v[0]) for v in series.values())
        hi = max(max(v[0]) for v in series.values())
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="desired")
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def grouped_bars(path: Path, groups: list[str], series: dict[str, tuple[list, list]],
                 xlabel: str, ylabel: str, title: str, ylim=None) -> Path:
    """Bars (mean, std) per group and series: {name: (means, stds)}."""
    fig, ax = plt.subplots(figsize=(5.8, 3.8))
    n = len(series)
    width = 0.8 / max(n, 1)
    for i, (name, (m, s)) in enumerate(series.items()):
        xs = [g + (i - (n - 1) / 2) * width for g in range(len(groups))]
        ax.bar(xs, m, width, yerr=s, capsize=3, label=name, color=colour_of(name))
    ax.set_xticks(range(len(groups)), groups)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    return _save(fig, path)
