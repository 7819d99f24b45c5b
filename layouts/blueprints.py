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
        rrb.TimeSeriesView(
            name="CoM rel. left foot [m]",
            origin="/",
            contents=[f"/{ep.COM_LEFT}", f"/{ep.REF_COM_LEFT}"],
        ),
        rrb.TimeSeriesView(
            name="CoM rel. right foot [m]",
            origin="/",
            contents=[f"/{ep.COM_RIGHT}", f"/{ep.REF_COM_RIGHT}"],
        ),
        rrb.TimeSeriesView(
            name="CoP rel. feet [m]", origin="/", contents=[f"/{ep.COP_LEFT}", f"/{ep.COP_RIGHT}"]
        ),
    ]


def live_blueprint() -> rrb.Blueprint:
    """Layout for a live session: 3D, CoM/CoP in both foot frames, planner health, events."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="device", origin=f"/{ep.WORLD}"),
                rrb.TextLogView(name="events", origin=f"/{ep.EVENTS}"),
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
                rrb.TextLogView(name="events", origin=f"/{ep.EVENTS}"),
                row_shares=[2, 1],
            ),
            rrb.Vertical(*_com_cop_views()),
            rrb.Vertical(
                rrb.TimeSeriesView(name="QP solve [ms]", origin=f"/{ep.SOLVE_MS}"),
                rrb.TimeSeriesView(
                    name="stale / failed plans",
                    origin="/",
                    contents=[f"/{ep.STALE}", f"/{ep.FAILED}"],
                ),
                rrb.TimeSeriesView(
                    name="mode, stance, steps, faults",
                    origin="/",
                    contents=[f"/{ep.MODE}", f"/{ep.STANCE}", f"/{ep.STEP}", f"/{ep.FAULTS}"],
                ),
            ),
            column_shares=[2, 3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


LAYOUTS = {"live": live_blueprint, "replay": replay_blueprint}
"""Layout name -> blueprint builder."""


def layout_path(name: str, directory: Path = LAYOUT_DIR) -> Path:
    """Path of the saved layout ``name`` (live or replay)."""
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
