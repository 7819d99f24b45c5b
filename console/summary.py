"""A session's summary: who, when, the metrics, the controllers used and the notes; as text.

Built live by :class:`console.recorder.Recorder` and from a recording by
:func:`console.replay.summarize`; both give equal objects. :func:`format_table` prints one or
several summaries side by side (``ddpc summary A.rrd B.rrd``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from console.metrics import SessionMetrics


@dataclass(frozen=True)
class SessionInfo:
    """The static facts of a session (the recording's info document)."""

    session: str
    """Session id (the Rerun recording id and the file's stem)."""
    user: str = ""
    """Whose session it was (preset user, else the profile name)."""
    format: int = 2
    """Recording format (layouts.paths.FORMAT)."""
    started: str = ""
    """Wall-clock start, ISO 8601 with the UTC offset."""
    extra: dict = field(default_factory=dict)
    """More facts (profile, software version...)."""

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SessionInfo:
        """The inverse of :meth:`as_dict` (unknown keys go to ``extra``)."""
        known = {k: d[k] for k in ("session", "user", "format", "started") if k in d}
        extra = dict(d.get("extra", {}))
        extra.update({k: v for k, v in d.items() if k not in known and k != "extra"})
        return cls(**known, extra=extra)


@dataclass(frozen=True)
class Note:
    """An operator's annotation in the recording."""

    t: float
    """Session time [s]."""
    level: str
    """NOTE (typed text) or MARK (a bookmark)."""
    text: str
    """What the operator wrote."""


@dataclass(frozen=True)
class ControllerUse:
    """One planner configuration that ran during the session."""

    code: int
    """Configuration code of the recording (``state/flags`` column 4) [-]."""
    controller: str
    """nominal, lip or ddpc."""
    model_id: str
    """G snapshot in force (empty: none)."""
    walking_s: float
    """Walking time under it [s]."""


@dataclass(frozen=True)
class SessionSummary:
    """Everything a clinician's session report holds."""

    info: SessionInfo
    """Who and when."""
    metrics: SessionMetrics
    """The figures."""
    controllers: tuple[ControllerUse, ...] = ()
    """Planner configurations in the order they first ran."""
    notes: tuple[Note, ...] = ()
    """Notes and bookmarks in time order."""

    def as_dict(self) -> dict:
        """JSON-ready dict (one history line)."""
        return {
            "session": self.info.session, "user": self.info.user, "started": self.info.started,
            "format": self.info.format, **self.metrics.as_dict(),
            "controllers": [asdict(c) for c in self.controllers],
            "notes": [asdict(n) for n in self.notes],
        }  # fmt: skip

    def controllers_text(self) -> str:
        """e.g. ``ddpc G003 (312.4 s), nominal (20.0 s)``; ``-`` without walking."""
        used = [c for c in self.controllers if c.walking_s > 0]
        if not used:
            return "-"
        return ", ".join(f"{c.controller}{' ' + c.model_id if c.model_id else ''} "
                         f"({c.walking_s:.1f} s)" for c in used)  # fmt: skip


def _num(x: float | None, fmt: str, scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x * scale, fmt)


ROWS: tuple[tuple[str, object], ...] = (
    ("user", lambda s: s.info.user or "-"),
    ("started", lambda s: s.info.started or "-"),
    ("duration [s]", lambda s: _num(s.metrics.duration_s, ".1f")),
    ("up-time [s]", lambda s: _num(s.metrics.uptime_s, ".1f")),
    ("walking time [s]", lambda s: _num(s.metrics.walking_s, ".1f")),
    ("steps", lambda s: str(s.metrics.steps)),
    ("distance [m]", lambda s: _num(s.metrics.distance_m, ".2f")),
    ("mean speed [m/s]", lambda s: _num(s.metrics.mean_speed_mps, ".3f")),
    ("falls", lambda s: str(s.metrics.falls)),
    ("e-stops", lambda s: str(s.metrics.estops)),
    ("faults", lambda s: ", ".join(f"{k} {v}" for k, v in s.metrics.faults.items() if v) or "-"),
    ("stance CoP offset x [mm]", lambda s: _num(s.metrics.cop_offset_x_m, ".1f", 1e3)),
    ("stance CoP offset y [mm]", lambda s: _num(s.metrics.cop_offset_y_m, ".1f", 1e3)),
    ("tracking error [m^2 s]", lambda s: _num(s.metrics.tracking_error, ".3g")),
    ("controllers (walking)", SessionSummary.controllers_text),
    ("notes", lambda s: str(len(s.notes))),
)
"""Label -> formatter of each line of the text report."""


def format_table(summaries: list[SessionSummary]) -> str:
    """The summaries side by side, one column each, then every note."""
    head = ["", *(s.info.session for s in summaries)]
    body = [[label, *(fn(s) for s in summaries)] for label, fn in ROWS]  # type: ignore[operator]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in [head, *body]]  # fmt: skip
    for s in summaries:
        for n in s.notes:
            lines.append(f"{s.info.session} t={n.t:9.2f} s {n.level}: {n.text}")
    return "\n".join(lines)
