"""The allocator tuning of the real-time processes."""

import sys

import numpy as np
import pytest

from ddpc.realtime import tune_allocator


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt is Linux-only")
def test_tune_allocator_applies_on_glibc_and_allocations_still_work():
    assert tune_allocator() is True
    assert tune_allocator() is True  # idempotent
    a = np.ones((300, 371))  # above the default 128 KiB mmap threshold
    b = a @ a.T
    assert b[0, 0] == pytest.approx(371.0)
