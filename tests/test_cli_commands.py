"""The ``ddpc`` command line offers every subcommand it lists, and a subcommand whose module
is missing is an error, not a command silently left out of the help."""

import pytest

from ddpc import cli


def test_every_listed_subcommand_is_offered():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert list(sub.choices) == list(cli.COMMANDS)


def test_a_missing_subcommand_module_raises(monkeypatch):
    monkeypatch.setitem(cli.COMMANDS, "ghost", "ddpc.cmd_ghost")
    with pytest.raises(ModuleNotFoundError, match=r"ddpc\.cmd_ghost"):
        cli.build_parser()
