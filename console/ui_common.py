"""Small helpers shared by the console's panels."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import viser

from console.session import ActionResult

OK_TTL = 12.0
"""How long an OK message stays on a panel [s] (a new fault clears it at once)."""
REFUSED_TTL = 40.0
"""How long a refusal stays on a panel [s]."""


class MessageBox:
    """A panel's message line: the last action's outcome, cleared once it is stale.

    An OK message goes after :data:`OK_TTL` or as soon as a new fault is latched (it no
    longer describes the device); a refusal after :data:`REFUSED_TTL`.
    """

    def __init__(self, gui: viser.GuiApi) -> None:
        self.md = gui.add_markdown("")
        self._at = 0.0
        self._ok = True
        self._edges = 0

    @property
    def content(self) -> str:
        """The text shown now."""
        return self.md.content

    def show(self, result: ActionResult, client: Any = None, fault_edges: int = 0) -> None:
        """Shows ``result`` here and as a notification to the ``client`` that acted."""
        self.md.content = f"**{'OK' if result.ok else 'REFUSED'}**: {result.message}"
        self._at, self._ok, self._edges = time.monotonic(), result.ok, fault_edges
        if client is not None:
            client.add_notification(
                "Done" if result.ok else "Refused",
                result.message,
                color="green" if result.ok else "red",
                auto_close_seconds=4.0 if result.ok else 8.0,
            )

    def note(self, text: str) -> None:
        """Shows a transient note (e.g. "working...")."""
        self.md.content = text
        self._at, self._ok = time.monotonic(), True

    def expire(self, fault_edges: int, now: float | None = None) -> None:
        """Clears the message when it is stale (see the class docstring)."""
        if not self.md.content:
            return
        now = time.monotonic() if now is None else now
        ttl = OK_TTL if self._ok else REFUSED_TTL
        if now - self._at > ttl or (self._ok and fault_edges > self._edges):
            self.md.content = ""


def set_md(handle: viser.GuiMarkdownHandle, text: str) -> None:
    """Sets a markdown's content only when it changed (each assignment is sent to every tab)."""
    if handle.content != text:
        handle.content = text


def on_click(button: viser.GuiButtonHandle, fn: Callable[[Any], None]) -> None:
    """Registers ``fn(client)`` as the click handler of ``button``."""

    @button.on_click
    def _(event: viser.GuiEvent) -> None:
        fn(event.client)
