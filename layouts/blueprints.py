"""Rerun blueprints for live sessions and for replay, built in code and saved as ``.rbl``.

``python -m layouts.blueprints`` (or :func:`save_layouts`) regenerates ``layouts/live.rbl``
and ``layouts/replay.rbl``; ``ddpc replay`` passes the replay one to the viewer.
"""

from __future__ import annotations

import sys
from pathlib import Path

import rerun.blueprint as rrb

from layouts import paths as ep

LAYOUT_DIR = Path(__file__).resolve().parent
"""Where the saved ``.rbl`` files live."""


def _com_cop_views() -> list[rrb.View]:
    return [
        rrb.TimeSeriesView(name="CoM and its plan rel. left foot [m]", origin=f"/{ep.COM_LEFT}"),
        rrb.TimeSeriesView(name="CoM and its plan rel. right foot [m]", origin=f"/{ep.COM_RIGHT}"),
        rrb.TimeSeriesView(name="CoP rel. feet [m]", origin=f"/{ep.COP}"),
    ]


def _events_view() -> rrb.View:
    return rrb.TextLogView(
        name="notes and events", origin="/", contents=[f"/{ep.NOTES}", f"/{ep.EVENTS}",
                                                       f"/{ep.CONFIG}"])  # fmt: skip


def live_blueprint() -> rrb.Blueprint:
    """Layout for a live session: 3D, CoM/CoP in both foot frames, planner health, events."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="device", origin=f"/{ep.WORLD}"),
                _events_view(),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                *_com_cop_views(),
                rrb.TimeSeriesView(name="QP solve [ms]", origin=f"/{ep.SOLVE_MS}"),
            ),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


def replay_blueprint() -> rrb.Blueprint:
    """Layout for replay: the live views plus mode/faults/steps and the time panel open."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="device", origin=f"/{ep.WORLD}"),
                _events_view(),
                row_shares=[2, 1],
            ),
            rrb.Vertical(*_com_cop_views()),
            rrb.Vertical(
                rrb.TimeSeriesView(name="QP solve [ms]", origin=f"/{ep.SOLVE_MS}"),
                rrb.TimeSeriesView(name="stale plans / failed solves", origin=f"/{ep.PLANS}"),
                rrb.TimeSeriesView(
                    name="mode, stance, step, faults, config", origin=f"/{ep.FLAGS}"
                ),
            ),
            column_shares=[2, 3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def compare_blueprint(runs: tuple[str, ...] = ("A", "B")) -> rrb.Blueprint:
    """Layout of a comparison recording (console.compare): the runs overlaid, aligned on walk
    start, on the walk_time timeline."""

    def overlay(name: str, leaf: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin="/", contents=[f"/{r}/{leaf}" for r in runs])

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                overlay("CoM rel. stance foot [m]", "com"),
                overlay("CoP rel. stance foot [m]", "cop"),
                overlay("step length [m]", "step_length"),
                row_shares=[3, 2, 2],
            ),
            rrb.Vertical(
                *(rrb.TextDocumentView(name=f"run {r}", origin=f"/{r}/info") for r in runs)
            ),
            column_shares=[4, 1],
        ),
        rrb.TimePanel(state="expanded", timeline=ep.WALK_TIMELINE),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


LAYOUTS = {"live": live_blueprint, "replay": replay_blueprint, "compare": compare_blueprint}
"""Layout name -> blueprint builder."""


def layout_path(name: str, directory: Path = LAYOUT_DIR) -> Path:
    """Path of the saved layout ``name`` (live, replay or compare)."""
    return directory / f"{name}.rbl"


def save_layouts(directory: Path = LAYOUT_DIR) -> dict[str, Path]:
    """Builds every blueprint and saves it as ``<name>.rbl`` under ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, build in LAYOUTS.items():
        path = layout_path(name, directory)
        build().save(ep.APP_ID, str(path))
        out[name] = path
    return out


if __name__ == "__main__":
    for name, path in save_layouts(Path(sys.argv[1]) if len(sys.argv) > 1 else LAYOUT_DIR).items():
        print(f"{name}: {path}")
