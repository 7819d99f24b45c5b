"""The simulated device under what the wire may ask (issue 12): pushes expire, device time never
goes back (fall + reset, profile change), and a running DDPC planner hook keeps planning after
a reset."""

import numpy as np
import pytest

from bridge.staleness import PlanGate
from core.ddpc_hook import DdpcHook, OnlineSpec
from core.hyper import Hyperparameters
from core.result import PlanResult
from sim.exoskeleton import SimulatedExoskeleton


@pytest.fixture(scope="module")
def exo_factory():
    return lambda: SimulatedExoskeleton("default")


def test_pushes_expire_and_a_flood_of_them_leaves_nothing_behind(exo_factory):
    """Why: "pushes are never removed, so 2,717 zero-force pushes slowed the device to ~0.02x
    real time, and reset does not recover it"."""
    exo = exo_factory()
    for _ in range(300):
        exo.command("push", force=0.0, duration=0.001)
        exo.tick()
        exo.tick()
    assert len(exo.plant.pushes.pushes) <= 1
    exo.command("push", force=10.0, duration=5.0)
    exo.command("reset")
    assert exo.plant.pushes.pushes == ()  # a reset ends the pushes still acting
    assert exo.tick().mode == "idle"


def _fall(exo) -> None:
    exo.apply_push(np.array([0.0, 3000.0, 0.0]), 0.5)
    for _ in range(3000):
        if exo.tick().mode == "fallen":
            return
    raise AssertionError("the push did not make the device fall")


def test_device_time_runs_on_through_fall_and_reset(exo_factory):
    """Why: "Reset after a fall restarts device time at 0 while seq continues"."""
    exo = exo_factory()
    for _ in range(200):
        exo.tick()
    _fall(exo)
    t_fall, seq_fall = exo.plant.time, exo.seq
    exo.command("reset")
    st = exo.tick()
    assert st.mode == "idle" and st.faults == 0
    assert st.t == pytest.approx(t_fall + exo.dt) and st.seq == seq_fall + 1
    assert exo.plant.ground_truth().com[2] > 0.8  # stood up again


def test_device_time_runs_on_through_a_profile_change(exo_factory):
    exo = exo_factory()
    for _ in range(100):
        exo.tick()
    t, seq = exo.plant.time, exo.seq
    exo.command("profile", name="user163_52kg")
    st = exo.tick()
    assert st.t == pytest.approx(t + exo.dt) and st.seq == seq + 1


class ReferencePlanner:
    """The QP's stand-in: plans the reference (the hook, its window and times are real)."""

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift=1, stamp=0.0, **tube):
        return PlanResult("solved", True, r_mu, r_eta, 0.0, 1, 1e-4, 1e-4, 0.0, 0.0, 0.0,
                          0.02, "ddpc", stamp)  # fmt: skip


def test_a_running_ddpc_planner_keeps_planning_after_a_fall_and_reset(exo_factory):
    """Why: "the running DDPC planner's plans are all rejected as future (1,370 of them)"."""
    exo = exo_factory()
    hook = DdpcHook(exo.gait_reference, Hyperparameters(), online=OnlineSpec(collect_until=1e9),
                    active_from_step=0)  # fmt: skip
    hook.planner = ReferencePlanner()
    gate = PlanGate()

    def run(ticks: int) -> list[str]:
        reasons = []
        for _ in range(ticks):
            st = exo.tick()
            hook.observe(st)
            if st.seq % 10 == 0 and st.mode != "fallen":
                seg = hook(st)
                if seg is not None:
                    reasons.append(gate.reason_to_reject(seg, "b", st.t, 0))
                    if not reasons[-1]:
                        gate.accept(seg, "b")
        return reasons

    exo.command("start")  # the hook plans only while the device walks
    before = run(1000)
    assert before.count("") >= 40, before
    _fall(exo)
    exo.command("reset")
    gate.forget()
    exo.command("start")  # a new walk: its window fills again (T_ini samples, 0.2 s)
    after = run(600)
    assert len(after) >= 30 and after.count("") == len(after), (len(after), after)


def test_reset_is_refused_while_an_estop_stop_is_still_running(exo_factory):
    """Found by the soak: a reset sent while the e-stop's controlled stop was still stepping
    held the device on one foot and it fell."""
    from core.errors import FaultError
    from core.types import Fault
    from sim.gait import SINGLE

    exo = exo_factory()
    exo.command("start")
    for _ in range(4000):
        if exo.tick().mode == "walking" and exo.ctl.segment.kind == SINGLE:
            break
    assert exo.ctl.segment.kind == SINGLE
    exo.command("estop")
    with pytest.raises(FaultError, match="wait until the device stands"):
        exo.command("reset")
    modes = []
    for _ in range(6000):
        modes.append(exo.tick().mode)
        if exo.ctl.finished:
            break
    # The mode says when a reset is accepted: estop while the stop runs, standing once done
    # (the ESTOP fault still latched), as the console and the operator read it.
    assert set(modes[:-1]) == {"estop"} and modes[-1] == "standing", sorted(set(modes))
    assert exo.tick().faults & Fault.ESTOP
    exo.command("reset")
    for _ in range(500):
        st = exo.tick()
    assert st.mode == "idle" and st.faults == 0 and exo.plant.ground_truth().com[2] > 0.8


def test_a_reset_after_a_fall_with_saturation_does_not_latch_limit_again(exo_factory):
    """Found by the E-STOP bench: a fall with the torques saturated latched LIMIT with FALL,
    and the saturation count of before the fall re-latched LIMIT at the first tick after the
    reset (the device stood, faults 0x20, every start refused)."""
    from core.types import Fault

    exo = exo_factory()
    exo.command("start")
    for _ in range(2000):
        exo.tick()
    exo.command("push", force=400.0, duration=0.3)
    for _ in range(4000):
        st = exo.tick()
        if st.mode == "fallen":
            break
    assert st.mode == "fallen" and st.faults & Fault.LIMIT, (st.mode, st.faults)
    exo.command("reset")
    faults = {exo.tick().faults for _ in range(2000)}
    assert faults == {0} and exo.tick().mode == "idle", faults
