"""docs/device-interface.md matches the code (issue 15, item 5): the command kinds it lists are
exactly the schema's, every one of them is handled by the device node (none falls through to
"unknown command"), and the planner setting kinds it names are those the console's planner
takes. A kind added to the code without the page, or to the page without the code, fails."""

import re
from pathlib import Path

from bridge import schema as s
from bridge.exo_commands import dispatch
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.planner_host import SETTING_KINDS
from bridge.session import free_port, listener, open_session
from bridge.testing import FakeExoskeleton
from core.errors import DdpcError

DOC = Path(__file__).resolve().parents[1] / "docs" / "device-interface.md"


def _bullet(text: str, struct: str) -> str:
    """The Encoding bullet of ``struct`` (from its `* `Name`:` to the next bullet)."""
    m = re.search(rf"^\* `{struct}`:(.*?)(?=^\* |^\*\*|^## )", text, re.S | re.M)
    assert m, f"no bullet for {struct} in {DOC.name}"
    return m.group(1)


def test_documented_command_kinds_are_the_schemas():
    bullet = _bullet(DOC.read_text(), "CommandWire")
    listed = bullet.split("Kinds:", 1)[1]
    kinds = set(re.findall(r"`([a-z_]+)`", listed))  # the kinds are the backticked words
    assert kinds == set(s.COMMAND_KINDS), (sorted(kinds - s.COMMAND_KINDS),
                                           sorted(s.COMMAND_KINDS - kinds))  # fmt: skip


def test_every_schema_kind_is_handled_by_the_device():
    sess = open_session(listener(free_port()))
    node = ExoNode(sess, FakeExoskeleton(), ExoNodeConfig("d1", require_planner=False))
    try:
        node.step()
        for kind in sorted(s.COMMAND_KINDS):
            cmd = s.CommandWire(v=s.SCHEMA_VERSION, device="d1", id=1, kind=kind,
                                value=0.1, duration=0.5, profile="default")  # fmt: skip
            try:
                dispatch(node, cmd)
            except DdpcError as exc:  # refused is fine (e.g. push while idle); unknown is not
                assert "unknown command" not in exc.message, (kind, exc.message)
    finally:
        node.close()
        sess.close()


def test_documented_planner_setting_kinds_are_the_planners():
    bullet = _bullet(DOC.read_text(), "PlannerCommandWire")
    m = re.search(r"takes one kind, `([a-z_]+)`", bullet)
    assert m, "the page should say which setting kinds the console's planner takes"
    assert (m.group(1),) == SETTING_KINDS
