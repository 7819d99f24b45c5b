"""Plan acceptance rules, the staleness ladder and the heartbeat monitor (pure logic)."""

import numpy as np
import pytest

from bridge.liveness import Counters, HeartbeatMonitor
from bridge.staleness import GateConfig, LivePlanner, PlanGate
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


def test_gate_plausibility_and_the_live_planner():
    g = PlanGate()
    live = LivePlanner("a", "ddpc")
    eta = np.array([0.0, 0.08, 0.83, 0.0, -0.08, 0.83])
    seg = PlanSegment(t0=1.0, dt=0.02, eta=np.tile(eta, (20, 1)), mu=np.zeros((20, 4)),
                      source="ddpc", seq=1, stamp=1.0)  # fmt: skip

    def moved(dx=0.0, **kw):
        e = seg.eta.copy()
        e[:, [0, 3]] += dx
        return PlanSegment(**{"t0": 1.0, "dt": 0.02, "eta": e, "mu": seg.mu, "seq": 1,
                              "stamp": 1.0, "source": "ddpc", **kw})  # fmt: skip

    assert g.reason_to_reject(seg, "a", 1.0, 0, live, eta) == ""
    assert g.reason_to_reject(seg, "b", 1.0, 0, live, eta) == "boot"
    assert g.reason_to_reject(moved(source="lip"), "a", 1.0, 0, live, eta) == "source"
    assert g.reason_to_reject(moved(source="nominal"), "a", 1.0, 0, live, eta) == ""
    assert g.reason_to_reject(seg, "a", 1.0, 0, LivePlanner("a"), eta) == ""  # no status yet
    assert g.reason_to_reject(moved(dt=1e9), "a", 1.0, 0, live, eta) == "dt"
    assert g.reason_to_reject(moved(dt=1e-4), "a", 1.0, 0, live, eta) == "dt"
    assert g.reason_to_reject(moved(dt=0.3), "a", 1.0, 0, live, eta) == "dt"  # 5.7 s horizon
    assert g.reason_to_reject(moved(0.14), "a", 1.0, 0, live, eta) == ""
    assert g.reason_to_reject(moved(0.16), "a", 1.0, 0, live, eta) == "implausible"
    assert g.reason_to_reject(moved(2.0), "a", 1.0, 0, live, None) == "implausible"  # > 1.5 m
    assert g.reason_to_reject(moved(0.5), "a", 1.0, 0, live, None) == ""  # no state to compare
    assert g.reason_to_reject(moved(0.5), "a", 1.0, 0, None, eta) == "implausible"  # standalone
    with pytest.raises(ConfigError, match="dt_min"):
        GateConfig(dt_min=0.1, dt_max=0.01)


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


def test_after_a_reset_plans_from_before_it_are_refused():
    """A plan computed just before a fall and delayed must not serve after the reset: the
    gate forgets the last sequence there, so before this rule a late plan of the falling walk
    was accepted and could arm the next walk with the falling walk's CoM."""
    g = PlanGate(GateConfig(max_lead=0.5))
    g.accept(_seg(7.0, 10), "a")
    g.forget(7.44)  # reset at device time 7.44 s
    late = _seg(7.40, 11)  # newer sequence, its horizon covers now, stamped before the reset
    assert g.reason_to_reject(late, "a", 7.45, 0) == "before"
    assert g.reason_to_reject(_seg(7.44, 12), "a", 7.45, 0) == ""  # from the reset's state on
    g.forget()  # a stop forgets the sequence but keeps the reset's time
    assert g.reason_to_reject(late, "a", 7.45, 0) == "before"
    g.forget(7.0)  # an earlier time never moves it back
    assert g.not_before == 7.44
