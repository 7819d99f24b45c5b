"""Names that become file names (users, presets): checked, never a path."""

from __future__ import annotations

import re

from core.errors import ConfigError

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_name(name: str, what: str = "user") -> str:
    """``name`` if it is a safe file name (letters, digits, ``_ . -``; 1-64 characters; not
    starting with a dot).

    Raises:
        ConfigError: Naming the bad name and the rule.
    """
    if not isinstance(name, str) or not _NAME.match(name) or name.endswith(".tmp"):
        raise ConfigError(
            f"{what} name {name!r} is not allowed: use 1-64 letters, digits, '_', '.' or '-', "
            "starting with a letter or digit",
            field=what,
        )
    return name
