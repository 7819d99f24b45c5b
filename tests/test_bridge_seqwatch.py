"""Receiver-side sequence accounting (loss vs reordering vs duplicates), slow-put records and
the device loop's own measurements."""

import pytest

from bridge.seqwatch import KEEP, SeqWatch, SlowPuts
from core.errors import ConfigError


def test_in_order_stream_has_no_loss():
    w = SeqWatch()
    assert [w.see(s) for s in range(5, 105)] == [0] * 100
    r = w.report()
    assert (r.received, r.first, r.last, r.missing, r.late, r.duplicates) == (100, 5, 104, 0, 0, 0)


def test_holes_late_arrivals_and_duplicates_are_told_apart():
    w = SeqWatch()
    opened = [w.see(s) for s in (1, 2, 5, 3, 3, 9, 2, 10)]
    assert opened == [0, 0, 2, 0, 0, 3, 0, 0]
    r = w.report()
    assert r.missing_seqs == (4, 6, 7, 8)  # 3 came late, 4 and 6-8 never
    assert (r.received, r.missing, r.late, r.duplicates) == (8, 4, 1, 2)
    assert r.as_dict()["missing_seqs"] == [4, 6, 7, 8]


def test_missing_list_is_capped_but_the_count_is_not():
    w = SeqWatch()
    w.see(0)
    w.see(KEEP * 3)
    r = w.report()
    assert r.missing == KEEP * 3 - 1 and len(r.missing_seqs) == KEEP
    assert r.missing_seqs[:3] == (1, 2, 3)


def test_slow_puts_keep_the_slow_seqs_and_the_max():
    sp = SlowPuts(0.0005)
    for seq, took in ((1, 0.00002), (2, 0.0011), (3, 0.0004), (4, 0.0005), (5, 0.003)):
        sp.record(seq, took)
    d = sp.as_dict()
    assert (d["count"], d["seqs"], d["max_ms"], d["threshold_ms"]) == (3, [2, 4, 5], 3.0, 0.5)
    with pytest.raises(ConfigError, match="threshold"):
        SlowPuts(0.0)


def test_loop_stats_count_overruns_and_match_round_trips():
    from bridge.loop_stats import LoopStats

    st = LoopStats(record=True)
    for took in (0.0002, 0.0015, 0.0009, 0.003):
        st.tick(took, 0.001)
    st.tick(0.5, 0.0)  # unpaced: never an overrun
    assert st.tick_overruns == 2 and st.tick_max == 0.5
    assert list(st.tick_ms) == [0.2, 1.5, 0.9, 3.0, 500.0]
    st.state_put(7, 0.007, wall=10.0, took=0.0006)
    st.state_put(8, 0.008, wall=10.001, took=0.00001)
    st.plan_arrived(0.007, 10.0025)  # the plan stamped with state 7
    st.plan_arrived(0.100, 10.003)  # no such state: not a round trip
    assert list(st.round_trips_ms) == [pytest.approx(2.5)]
    assert st.slow_puts.seqs == [7] and list(st.put_ms) == [0.6, 0.01]
    quiet = LoopStats()
    quiet.tick(0.002, 0.001)
    quiet.state_put(1, 0.001, 1.0, 0.001)
    quiet.plan_arrived(0.001, 1.001)
    assert quiet.tick_overruns == 1 and not quiet.tick_ms and not quiet.round_trips_ms
    assert quiet.slow_puts.count == 1


def test_a_restarted_sender_starts_the_accounting_over():
    from bridge.seqwatch import RESTART_BELOW

    w = SeqWatch()
    for s in range(1, RESTART_BELOW + 10):
        w.see(s)
    w.see(RESTART_BELOW)  # within the window: a duplicate, not a restart
    assert (w.duplicates, w.restarts) == (1, 0)
    assert [w.see(s) for s in (1, 2, 4)] == [0, 0, 1]  # the sender began again at 1
    r = w.report()
    assert (r.restarts, r.first, r.last, r.missing, r.missing_seqs) == (1, 1, 4, 1, (3,))
    assert r.received == RESTART_BELOW + 9 + 1 + 3
