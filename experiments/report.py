"""Tables of the experiments: CSV and Markdown from lists of flat dicts, and group statistics."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from experiments.parallel import write_text


def group(rows: Iterable[dict], *keys: str) -> dict[tuple, list[dict]]:
    """Rows grouped by the values of ``keys`` (insertion order kept)."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return out


def values(rows: list[dict], key: str) -> np.ndarray:
    """The finite values of ``key`` over ``rows``."""
    v = np.array([r[key] for r in rows if isinstance(r.get(key), int | float)], dtype=float)
    return v[np.isfinite(v)]


def mean_std(rows: list[dict], key: str) -> tuple[float, float, int]:
    """Mean, standard deviation (ddof 0) and count of the finite values of ``key``."""
    v = values(rows, key)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std()), int(v.size)


def _fmt(v: Any, digits: int) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def to_csv(rows: list[dict], columns: list[str]) -> str:
    """CSV text with a header row."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else r.get(c) for c in columns])
    return buf.getvalue()


def to_markdown(rows: list[dict], columns: list[str], digits: int = 4) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_fmt(r.get(c), digits) for c in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_table(out: Path, name: str, rows: list[dict], columns: list[str],
                title: str = "", digits: int = 4) -> tuple[Path, Path]:
    """Writes ``name.csv`` and ``name.md`` (with a title line) atomically."""
    md = (f"## {title}\n\n" if title else "") + to_markdown(rows, columns, digits)
    return (write_text(out / f"{name}.csv", to_csv(rows, columns)),
            write_text(out / f"{name}.md", md))


def ok_runs(rows: list[dict]) -> list[dict]:
    """Runs that produced metrics (not an error)."""
    return [r for r in rows if "error" not in r]


def errors(rows: list[dict]) -> list[str]:
    """One line per failed run."""
    return [f"{r.get('run_id', r.get('task', '?'))}: {r['error']}" for r in rows if "error" in r]


def summary_rows(groups: dict[tuple, list[dict]], keys: tuple[str, ...],
                 stats: dict[str, Callable[[list[dict]], Any]]) -> list[dict]:
    """One row per group: the key values and each named statistic."""
    return [{**dict(zip(keys, k, strict=True)), **{n: f(rs) for n, f in stats.items()}}
            for k, rs in groups.items()]
