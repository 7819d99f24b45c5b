"""Wall-clock pacing of the device loop, on a fake clock (exact, no real sleeping)."""

import math

import pytest

from bridge import pacing
from bridge.pacing import Pacer
from core.errors import ConfigError


class FakeClock:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def perf_counter(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(pacing.time, "perf_counter", c.perf_counter)
    monkeypatch.setattr(pacing.time, "sleep", c.sleep)
    return c


def test_ticks_end_on_the_schedule(clock):
    p = Pacer(dt=0.001, speed=2.0)
    for _ in range(4):
        clock.now += 0.0002  # work of one tick
        assert p.wait_next() is False
    assert clock.now == pytest.approx(100.002)  # 4 ticks of 0.5 ms
    assert clock.slept == pytest.approx([0.0003] * 4)


def test_small_lag_is_made_up_and_large_lag_resyncs(clock):
    p = Pacer(dt=0.001, speed=1.0, max_lag=0.05)
    clock.now += 0.010  # a 10 ms tick: behind by 9 ms, caught up without sleeping
    assert p.wait_next() is False and clock.slept == []
    clock.now += 0.100  # a 100 ms stall: behind by 108 ms > max_lag
    assert p.wait_next() is True
    clock.now += 0.0004
    p.wait_next()
    assert clock.slept == pytest.approx([0.0006])  # the schedule restarted from the stall


def test_unpaced_never_sleeps_and_bad_values_are_refused(clock):
    p = Pacer(dt=0.001, speed=math.inf)
    assert not any(p.wait_next() for _ in range(10)) and clock.slept == []
    with pytest.raises(ConfigError, match="Pacer"):
        Pacer(dt=0.001, speed=0.0)
