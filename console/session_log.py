"""Every session lands in its user's history, even when the console is killed.

At the start of a session :meth:`SessionLog.begin` writes a small marker
``sessions/<id>.open`` (atomically) naming the user and the recording; :meth:`SessionLog.end`
appends the final summary to the user's history (:class:`store.history.SessionHistory`)
and removes the marker. A console killed in between leaves the marker: the next start calls
:meth:`SessionLog.recover`, which summarizes that recording (up to its last flush) and appends
it, marked ``recovered``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from console.replay import summarize
from console.summary import SessionSummary
from core.errors import DataError
from sim.atomic import write_text_atomic
from store.history import SessionHistory


@dataclass(frozen=True)
class Recovered:
    """What :meth:`SessionLog.recover` did with one left-over session."""

    session: str
    """Session id."""
    user: str
    """Its user."""
    appended: bool
    """Whether a history line was added (False: already there, or nothing recorded)."""
    message: str
    """What happened, for the console's output."""


class SessionLog:
    """Session markers in ``<data>/sessions`` and the users' histories in ``<data>/users``."""

    def __init__(self, data_root: str | Path) -> None:
        self.root = Path(data_root)
        self.sessions = self.root / "sessions"
        self.history = SessionHistory(self.root)

    def _marker(self, session: str) -> Path:
        return self.sessions / f"{session}.open"

    def begin(self, session: str, user: str, rrd: Path) -> None:
        """Notes that ``session`` of ``user`` is being recorded into ``rrd``."""
        self.history.path(user)  # a bad user name is refused before anything is recorded
        write_text_atomic(self._marker(session), json.dumps({"user": user, "rrd": str(rrd)}))

    def entry(self, summary: SessionSummary, rrd: Path, recovered: bool = False) -> dict:
        """The history line of a session."""
        try:
            rel = str(Path(rrd).resolve().relative_to(self.root.resolve()))
        except ValueError:
            rel = str(rrd)
        return {**summary.as_dict(), "recording": rel, "recovered": recovered}

    def end(self, summary: SessionSummary, rrd: Path) -> bool:
        """Appends the session's final summary to its user's history; removes the marker."""
        added = self.history.append(summary.info.user, self.entry(summary, rrd))
        self._marker(summary.info.session).unlink(missing_ok=True)
        return added

    def recover(self, skip: str = "") -> list[Recovered]:
        """Summarizes and appends every session left open by a killed console (but ``skip``)."""
        out = []
        for marker in sorted(self.sessions.glob("*.open")):
            session = marker.stem
            if session == skip:
                continue
            try:
                info = json.loads(marker.read_text())
                user, rrd = str(info["user"]), Path(info["rrd"])
            except (OSError, ValueError, KeyError) as exc:
                out.append(Recovered(session, "", False, f"unreadable marker {marker}: {exc}"))
                continue
            try:
                s = summarize(rrd)
            except DataError as exc:
                marker.unlink(missing_ok=True)
                out.append(Recovered(session, user, False, f"nothing to recover: {exc.message}"))
                continue
            user = s.info.user or user  # a preset loaded during the session named its user
            added = self.history.append(user, self.entry(s, rrd, recovered=True))
            marker.unlink(missing_ok=True)
            out.append(Recovered(session, user, added,
                                 f"recovered {s.metrics.duration_s:.1f} s of session {session} "
                                 f"into {user}'s history"))  # fmt: skip
        return out
