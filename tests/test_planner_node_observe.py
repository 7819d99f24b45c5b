"""The planner node plans what the in-process hook plans on the same state stream.

In-process (``ddpc walk``, ``ddpc eval``) the DDPC hook sees every 1 kHz state through
``observe`` (its CoP samples are means over each dt, as G's collection data) and plans at
100 Hz. Over Zenoh the planner node gets the same states as messages and must do the same:
call ``observe`` on every received state, then plan on the last one. The reference here is the
in-process walk itself (``walk_session`` with the hook's ``observe`` on every tick); its
recorded state stream is then published to a :class:`bridge.planner_node.PlannerNode` in
lock-step (one replanning slot at a time), and every plan the node publishes must equal the
in-process plan of the same state, to the last bit of the wire's float64.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zenoh

from bridge.codec import MsgpackCodec
from bridge.keys import DeviceKeys
from bridge.planner_adapter import HookPlanner
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import free_port, listener, open_session
from core.ddpc_hook import DdpcHook
from core.model import DataDrivenModel
from core.synthetic import lip_walk_data
from experiments.controllers import hyper_for
from sim.exoskeleton import SimulatedExoskeleton
from sim.walk_session import SessionConfig, walk_session

DEVICE = "observe1"
RATE = 4000.0
"""States published per second at most: under the node's state limit (``limits.STATE``, 5000/s
with a 2000 burst), which drops the excess as it would a flood. Unpaced, this machine published
the 4500 states at 7200/s (2000 + 0.62 s x 5000 tokens, a margin of 600), and a faster CPU lost
the first state of a slot at t = 3.4 s [1/s]."""


@pytest.fixture(scope="module")
def in_process():
    """A 4.5 s walk in-process with the DDPC hook planning on every slot (observe on every
    tick): its states and plans (by state seq). The plans are not executed (a synthetic G is
    not meant to walk the device); the comparison only needs one state stream seen twice."""
    hp = hyper_for(10, 20, 0.02, 400)
    mu, eta = lip_walk_data(hp.T, hp.dt, seed=0)  # a LIP G: plausible plans, cheap to fit
    model = DataDrivenModel.fit(mu, eta, hp.t_ini, hp.N, ridge=1e-8)
    exo = SimulatedExoskeleton("default")
    gait = exo.gait_reference
    hook = DdpcHook(gait, hp, model)
    states, plans = [], {}

    def planner(s):
        plans[s.seq] = hook(s)
        return None  # the device walks the nominal gait: a state stream that never falls

    def on_tick(s):
        hook.observe(s)
        states.append(s)

    walk_session(exo, SessionConfig(duration=4.5), planner, on_tick)
    return states, plans, (gait, hp, model)


def test_planner_node_plans_equal_in_process_plans_with_observe(in_process):
    states, plans, (gait, hp, model) = in_process
    solved = {seq for seq, seg in plans.items() if seg is not None}
    assert len(solved) > 80, "the in-process hook must plan for the comparison to mean much"
    codec, keys = MsgpackCodec(), DeviceKeys(DEVICE)
    got: dict[float, object] = {}
    arrived = threading.Condition()

    def on_plan(sample):
        seg = codec.decode_plan(sample.payload.to_bytes(), DEVICE).segment
        with arrived:
            got[seg.stamp] = seg
            arrived.notify_all()

    sess = open_session(listener(free_port()))
    node = PlannerNode(sess, HookPlanner(DdpcHook(gait, hp, model)), PlannerNodeConfig(DEVICE))
    sub = sess.declare_subscriber(keys.plan, on_plan)
    pub = sess.declare_publisher(keys.state, congestion_control=zenoh.CongestionControl.BLOCK)
    node.start()
    next_put = time.perf_counter()
    try:
        for s in states:
            next_put += 1.0 / RATE
            time.sleep(max(0.0, next_put - time.perf_counter()))
            pub.put(codec.encode_state(s, DEVICE))
            if s.seq in plans:  # the first state of a replanning slot: wait for its plan
                with arrived:
                    assert arrived.wait_for(lambda s=s: s.t in got, timeout=30.0), (
                        f"no plan for the state at t={s.t:.3f} s; node counters "
                        f"{node.counters.snapshot()}")
    finally:
        node.stop()
        sub.undeclare()
        pub.undeclare()
        sess.close()
    assert node.counters.snapshot().get("state_drop_rate", 0) == 0, "states lost to the limit"
    by_t = {s.t: s.seq for s in states}
    for t, seg in got.items():
        ref = plans.get(by_t[t])
        if by_t[t] not in plans:  # the node's first slot (t = 1 ms) has no in-process twin
            continue
        if ref is None:
            assert seg.source == "nominal", f"t={t:.3f}: node planned where in-process did not"
            continue
        assert seg.source == "ddpc", f"t={t:.3f}: in-process planned, the node did not"
        assert seg.t0 == ref.t0 and seg.dt == ref.dt
        np.testing.assert_array_equal(seg.eta, ref.eta, err_msg=f"eta of the plan at t={t:.3f}")
        np.testing.assert_array_equal(seg.mu, ref.mu, err_msg=f"mu of the plan at t={t:.3f}")
    # Every in-process plan has its twin (a slot of the node with no in-process twin, the
    # first one or the last state's if the node got to it before stopping, is not compared).
    assert {by_t[t] for t, seg in got.items() if seg.source == "ddpc" and by_t[t] in plans
            } == solved
