"""The console's node processes: their priority above the console's (where the OS allows)."""

from __future__ import annotations

import os
import sys

import pytest

from console.nodes import NODE_PRIORITY_BOOST, NodeProcess, niceness

pytestmark = pytest.mark.skipif(not hasattr(os, "setpriority"), reason="POSIX priorities")


def _may_raise_priority() -> bool:
    """Whether this process may lower a child's nice below its own (root, CAP_SYS_NICE)."""
    import resource

    if os.geteuid() == 0:
        return True
    soft, _ = resource.getrlimit(resource.RLIMIT_NICE)  # allowed: nice >= 20 - soft
    return soft != resource.RLIM_INFINITY and 20 - soft <= niceness(0) - NODE_PRIORITY_BOOST


def test_a_node_runs_above_the_console_where_allowed(tmp_path):
    code = "import os, time; print(os.getpriority(os.PRIO_PROCESS, 0), flush=True); time.sleep(1)"
    node = NodeProcess("probe", [sys.executable, "-c", code], tmp_path)
    assert node.proc.wait(timeout=60) == 0
    node.stop()
    seen = int(node.log_path.read_text().split()[-1])
    mine = niceness(0)
    if _may_raise_priority():
        assert seen == max(-20, mine - NODE_PRIORITY_BOOST) and node.boosted
    else:
        assert seen == mine and not node.boosted


def test_niceness_of_a_missing_process_is_none():
    assert niceness(2**22 + 12345) is None
