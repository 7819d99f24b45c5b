"""Rerun entity paths of a session recording: one place for the recorder, layouts and replay.

Format 2 (the lean recording, see :mod:`console.lean`): the per-sample streams are *rows*
kept on a :data:`ROW_PERIOD_S` grid of the session clock plus every sample where the mode,
stance, step, faults or planner configuration changed (so those are exact to the 1 kHz tick);
every row stream below marked "row" has one value per row, all with the same times, and the
flags hold the values in force at each row. The metrics of :mod:`console.metrics` are
computed from exactly these rows, live and in replay.
"""

from __future__ import annotations

APP_ID = "exo-ddpc"
"""Rerun application id of every session (a layout applies only to the same id)."""
TIMELINE = "sim_time"
"""Timeline of the session clock (device time, kept monotonic across device restarts)."""
WALK_TIMELINE = "walk_time"
"""Timeline of a comparison recording: time since each run's walk start [s]."""
FORMAT = 2
"""Version of this layout, stored in :data:`INFO` (format 1: every 1 kHz state, no info)."""

ROW_PERIOD_S = 0.02
"""Grid of the row streams [s]: the planner's data-driven model samples at dt = 0.02 s."""
VIEW_PERIOD_S = 0.1
"""Grid of what only the eye uses: joints, planner health, the 3D scene [s]."""

COM_LEFT = "com/left"
"""row (6): CoM relative to the left foot (x, y, z) then its planned reference [m]."""
COM_RIGHT = "com/right"
"""row (6): CoM relative to the right foot (x, y, z) then its planned reference [m]."""
COP = "cop"
"""row (4): CoP relative to the left foot (x, y) and to the right foot (x, y) [m]."""
FLAGS = "state/flags"
"""(5) at the rows where any of them changed and at the last row of every flush: mode code,
stance (0 left, 1 right), step index, fault bits, config code (each row holds the newest)."""
FOOTHOLDS = "state/footholds"
"""(8) at the first sample, each stance switch, mode change and device restart: left and
right sole centres in the world (x, y, z each) [m], mode code, device epoch [-]."""
CONFIG = "planner/config"
"""Text, one per new planner configuration: ``config <code>: <controller> <G id>``."""
JOINTS = "state/q"
"""(12) joint positions on the view grid [rad]."""
SOLVE_MS = "planner/solve_ms"
"""Largest QP solve time reported in each view period [ms]."""
PLANS = "planner/plans"
"""(2) plans served stale and failed solves so far, on the view grid [-]."""
EVENTS = "events"
"""Text log: profile changes, G rebuilds, faults, operator actions."""
NOTES = "notes"
"""Text log: the operator's notes and bookmarks (level NOTE or MARK)."""
INFO = "session/info"
"""Static JSON document: format, session id, user, start time, software version."""
WORLD = "world"
"""3D on the view grid: CoM, CoP, feet points and the planned CoM path."""

PLAN_EVERY = 5
"""The planned path is drawn on every ``PLAN_EVERY``-th view row [-]."""

ROW_WIDTHS = {COM_LEFT: 6, COM_RIGHT: 6, COP: 4}
"""Row streams and their widths (one value per row; replay joins them on time)."""
FLAGS_WIDTH = 5
"""Width of :data:`FLAGS` (joined as of each row's time)."""
