"""Two-process fuzz-and-flood soak (slow): the MuJoCo device walks under a planner while a
third process floods every key the planner and operator roles may publish with random,
mutated and forged messages for 60 s (mutual TLS, the flooder holding those certificates).

What must hold: the device keeps walking or, if the loaded machine starves the planner past its
heartbeat timeout, stands under control (never falls); every e-stop sent through the flood is
acknowledged and shows latched in the state stream; the memory of both nodes stays flat after
warm-up; the forgeries are refused and counted. The latencies are printed (measured, not
asserted: ``ddpc bench bridge`` reports them against the 100 ms target).
"""

import pytest

from core.types import Fault
from tests.bench.soak import BURST, report, run_soak

pytestmark = pytest.mark.slow

FLAT_MB = 20.0
"""Largest RSS growth of a node over the second half of the run [MB] (warm-up steps of
5-100 MB happen once the flood starts; main's sequence accounting grew by ~0.4 GB/s)."""


def test_fuzz_and_flood_while_walking(tmp_path):
    res = run_soak(60.0, tmp=tmp_path)
    print("\n" + report(res))
    assert res.flood.get("messages", 0) > 10_000, (res.flood, res.notes)  # it flooded
    assert res.cycles >= 1, res.notes
    assert res.unacked == 0 and len(res.ack_ms) == res.cycles * (1 + BURST)
    assert len(res.latch_ms) == res.cycles, res.notes  # every e-stop seen latched
    assert "fallen" not in res.modes and not res.faults_seen & Fault.FALL
    assert not res.faults_seen & Fault.QP_FAILURE, hex(res.faults_seen)  # forged claims
    assert res.walk_modes <= {"walking", "stopping", "standing"}, res.walk_modes
    if res.walk_modes - {"walking"}:  # stood under control: only after a planner loss
        assert res.faults_seen & Fault.PLANNER_LOST, (res.walk_modes, hex(res.faults_seen))
    for node in ("device", "planner"):
        assert res.late_growth_mb(node) < FLAT_MB, report(res)
    d, p = res.device, res.planner
    assert d.get("plan_rejected_boot", 0) > 0 and d.get("planner_hb_other_boot", 0) > 0
    # forged under the live planner's boot id: refused for the signature, plans and beats
    assert d.get("plan_rejected_signature", 0) > 0 and d.get("plan_accepted", 0) > 0
    assert d.get("planner_hb_drop_signature", 0) > 0
    assert not res.faults_seen & Fault.LIMIT, hex(res.faults_seen)  # walked without saturating
    assert d.get("cmd_refused_rate", 0) > 0 and d.get("cmd_drop_oversize", 0) > 0
    # the planner's settings key, flooded as the operator (forged states need the device's
    # key: the state memory attack is tests/test_bridge_hardening.py's, in process)
    # (their size limit is the transport's 1 MiB since G travels in them: the flood's oversize
    # messages of 2-70 kB fit; tests/test_bridge_hardening.py checks the transport's bound)
    assert p.get("planner_cmd_drop_malformed", 0) > 0
    assert d.get("callback_errors", 0) == 0 and p.get("callback_errors", 0) == 0
