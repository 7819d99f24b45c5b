"""Receiver-side sequence accounting (loss vs reordering vs duplicates) and slow-put records."""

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
