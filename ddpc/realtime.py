"""Process-wide settings for the real-time paths (the 100 Hz planner, the 1 kHz loop).

glibc serves every allocation above its mmap threshold (128 KiB at first) with fresh pages
from the kernel and returns them on free, so each G fit or QP setup of a few hundred KiB
pays hundreds of page faults (measured: 0.55 ms of a 2.1 ms fit at T=400). Raising the
thresholds keeps freed memory in the heap for reuse, as real-time processes usually do.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

# mallopt parameters from <malloc.h>.
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3

MIB = 1 << 20


def tune_allocator(
    mmap_threshold: int = 32 * MIB, trim_threshold: int = 128 * MIB, top_pad: int = 16 * MIB
) -> bool:
    """Keeps large freed blocks in the heap (glibc only; elsewhere a no-op).

    Args:
        mmap_threshold: Allocations at least this large still get their own mapping [B].
        trim_threshold: Free heap top kept before returning memory to the kernel [B].
        top_pad: Extra heap grown per expansion [B].

    Returns:
        Whether the allocator was tuned.
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = mallopt(_M_MMAP_THRESHOLD, mmap_threshold) == 1
    ok &= mallopt(_M_TRIM_THRESHOLD, trim_threshold) == 1
    ok &= mallopt(_M_TOP_PAD, top_pad) == 1
    return bool(ok)
