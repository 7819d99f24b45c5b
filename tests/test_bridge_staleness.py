"""Plan acceptance rules, the staleness ladder and the heartbeat monitor (pure logic)."""

import numpy as np
import pytest

from bridge.liveness import Counters, HeartbeatMonitor
from bridge.staleness import GateConfig, PlanGate
from core.errors import ConfigError
from core.types import Fault, PlanSegment


def _seg(t0, seq, n=20, dt=0.02):
    return PlanSegment(t0=t0, dt=dt, eta=np.zeros((n, 6)), mu=np.zeros((n, 4)), seq=seq, stamp=t0)


def test_gate_reasons():
    g = PlanGate(GateConfig(max_lead=0.5))
    assert g.reason_to_reject(_seg(1.0, 1), "a", 1.2, 0) == ""
    assert g.reason_to_reject(_seg(1.0, 1), "a", 1.381, 0) == "stale"  # t_end 1.38 < now
    assert g.reason_to_reject(_seg(1.0, 1), "a", 1.38, 0) == ""  # last point still ahead
    assert g.reason_to_reject(_seg(1.6, 1), "a", 1.0, 0) == "future"
    assert g.reason_to_reject(_seg(1.0, 1), "a", 1.0, Fault.PLANNER_LOST) == "latched"
    assert g.reason_to_reject(_seg(1.0, 1), "a", 1.0, Fault.STALE_PLAN) == ""  # informational
    g.accept(_seg(1.0, 5), "a")
    assert g.reason_to_reject(_seg(1.01, 5), "a", 1.01, 0) == "out_of_order"
    assert g.reason_to_reject(_seg(1.01, 6), "a", 1.01, 0) == ""
    assert g.reason_to_reject(_seg(1.01, 1), "b", 1.01, 0) == ""  # a new planner process


def test_ladder_rungs():
    g = PlanGate(GateConfig(fresh_for=0.05))
    assert g.rung(1.0, planner_lost=False) == "nominal"
    g.accept(_seg(1.0, 1), "a")
    assert g.rung(1.04, False) == "plan"
    assert g.rung(1.2, False) == "last"
    assert g.rung(1.39, False) == "nominal"
    assert g.rung(1.04, True) == "stand"
    g.forget()
    assert g.rung(1.04, False) == "nominal"
    with pytest.raises(ConfigError):
        GateConfig(max_lead=0.0)


def test_heartbeat_monitor():
    m = HeartbeatMonitor(timeout=0.1)
    st = m.state(5.0)
    assert (st.seen, st.alive, st.age) == (False, False, float("inf"))
    m.beat("boot1", 5.0)
    assert m.state(5.1).alive and not m.state(5.1001).alive
    m.beat("boot1", 5.2)
    assert not m.state(5.2).restarted
    assert not m.beat("boot2", 5.25)  # another process while boot1 is live: ignored
    assert m.state(5.25).boot == "boot1" and not m.state(5.25).restarted
    assert m.other_boots == 1
    assert m.beat("boot2", 5.35)  # boot1 silent past the timeout: boot2 takes over
    assert m.state(5.35).restarted and m.state(5.35).boot == "boot2"
    m.clear()
    assert not m.state(5.35).restarted
    with pytest.raises(ConfigError):
        HeartbeatMonitor(timeout=0)


def test_counters():
    c = Counters()
    c.inc("a")
    c.inc("a", 4)
    assert c.get("a") == 5 and c.get("b") == 0 and c.snapshot() == {"a": 5}
