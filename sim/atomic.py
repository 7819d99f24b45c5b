"""Atomic file writes: the one implementation every writer of the project uses.

The content goes to a temporary file in the destination's folder, is flushed and fsynced,
then renamed over the destination (``os.replace``) and the folder is fsynced, so a crash or a
failing write leaves either the old file or the new one, never a partial file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def write_atomic(path: str | Path, write: Callable[[BinaryIO], None], mode: int = 0o644) -> Path:
    """Writes a file atomically.

    Args:
        path: Destination; its folder is created if missing.
        write: Writes the content into the binary file object it is given.
        mode: Permission bits of the result (mkstemp alone would make it private).

    Returns:
        The destination path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """:func:`write_atomic` of a bytes object."""
    return write_atomic(path, lambda f: f.write(data))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` of UTF-8 text."""
    return write_bytes_atomic(path, text.encode("utf-8"))
