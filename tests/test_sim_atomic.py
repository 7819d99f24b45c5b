"""The one atomic writer: content lands whole or not at all."""

import os

import pytest

from sim import atomic
from sim.atomic import write_bytes_atomic, write_text_atomic


def test_writes_creates_folder_and_is_readable(tmp_path):
    p = write_text_atomic(tmp_path / "a" / "b.txt", "hello")
    assert p.read_text() == "hello"
    assert oct(p.stat().st_mode & 0o777) == oct(0o644)
    assert os.listdir(p.parent) == ["b.txt"]


def test_failing_write_keeps_the_old_file_and_no_temp(tmp_path, monkeypatch):
    p = write_bytes_atomic(tmp_path / "x.bin", b"old")

    def broken_fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="disk full"):
        write_bytes_atomic(p, b"new")
    assert p.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["x.bin"]
