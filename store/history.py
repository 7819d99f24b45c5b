"""Per-user session history: one JSON line per session, appended atomically.

``<data>/users/<user>/sessions.jsonl``. An append rewrites the file through a temporary file
and a rename (:func:`sim.atomic.write_bytes_atomic`) under an exclusive lock, so a console
killed at any instant leaves the history as it was before or after the append, never a torn
line, and two consoles appending at once both land. Appends are idempotent by session id.
"""

from __future__ import annotations

import fcntl
import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from core.errors import DataError
from sim.atomic import write_bytes_atomic
from store.names import check_name


class SessionHistory:
    """The session histories of every user under ``<data>/users``."""

    def __init__(self, data_root: str | Path) -> None:
        self.dir = Path(data_root) / "users"

    def path(self, user: str) -> Path:
        """The user's history file."""
        return self.dir / check_name(user) / "sessions.jsonl"

    def users(self) -> list[str]:
        """Users with a history, sorted."""
        return sorted(p.parent.name for p in self.dir.glob("*/sessions.jsonl"))

    @contextmanager
    def _locked(self, user: str) -> Iterator[Path]:
        path = self.path(user)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path.parent / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield path
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def append(self, user: str, entry: dict) -> bool:
        """Appends one session (``entry["session"]`` names it); False if it is there already.

        Raises:
            ConfigError: A bad user name.
            DataError: An entry without a session id, or one that is not JSON.
        """
        if not entry.get("session"):
            raise DataError("a history entry needs its session id ('session')")
        line = json.dumps(entry, allow_nan=False, sort_keys=True) + "\n"
        with self._locked(user) as path:
            old = path.read_bytes() if path.is_file() else b""
            if any(e.get("session") == entry["session"] for e in _parse(old, path)):
                return False
            write_bytes_atomic(path, old + line.encode("utf-8"))
        return True

    def entries(self, user: str) -> list[dict]:
        """The user's sessions, oldest first ([] without a history).

        Raises:
            DataError: A line that is not a JSON object (the file was edited by hand).
        """
        path = self.path(user)
        return _parse(path.read_bytes(), path) if path.is_file() else []

    def sessions(self) -> set[str]:
        """Every session id in every user's history."""
        return {e["session"] for u in self.users() for e in self.entries(u)}


def _parse(data: bytes, path: Path) -> list[dict]:
    out = []
    for i, line in enumerate(data.decode("utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
        except json.JSONDecodeError as exc:
            raise DataError(f"{path}:{i} is not a JSON line ({exc}); fix or remove it",
                            path=str(path), line=i) from exc  # fmt: skip
        if not isinstance(e, dict):
            raise DataError(f"{path}:{i} is not a JSON object", path=str(path), line=i)
        out.append(e)
    return out
