"""Small helpers shared by the console's panels."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from console.session import ActionResult


def report(gui_md: viser.GuiMarkdownHandle, result: ActionResult, client: Any = None) -> None:
    """Shows an action's outcome in a panel's message area and as a client notification."""
    icon = "OK" if result.ok else "REFUSED"
    gui_md.content = f"**{icon}**: {result.message}"
    if client is not None:
        client.add_notification(
            "Done" if result.ok else "Refused",
            result.message,
            color="green" if result.ok else "red",
            auto_close_seconds=4.0 if result.ok else 8.0,
        )


def set_md(handle: viser.GuiMarkdownHandle, text: str) -> None:
    """Sets a markdown's content only when it changed (each assignment is sent to every tab)."""
    if handle.content != text:
        handle.content = text


def on_click(button: viser.GuiButtonHandle, fn: Callable[[Any], None]) -> None:
    """Registers ``fn(client)`` as the click handler of ``button``."""

    @button.on_click
    def _(event: viser.GuiEvent) -> None:
        fn(event.client)


def parse_floats(text: str, what: str, n: int | None = None) -> tuple[float, ...]:
    """Parses "1, 2.5, 3" into floats; raises ConfigError naming ``what`` when malformed."""
    from core.errors import ConfigError

    parts = [p for p in text.replace(";", ",").replace(" ", ",").split(",") if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as exc:
        raise ConfigError(f"{what}: {text!r} is not a list of numbers", field=what) from exc
    if n is not None and len(values) != n:
        raise ConfigError(f"{what} needs {n} numbers, got {len(values)}", field=what)
    return values
