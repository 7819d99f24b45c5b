"""The planner registry (core.planners): a planner added by one module is offered by the CLI
and the console, carried by the plan schema and run by eval, with no other file touched."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from core import planners
from core.errors import BridgeError, ConfigError
from core.types import PlanSegment
from tests.browser.harness import wait_for

ROOT = Path(__file__).resolve().parents[1]

TOY = textwrap.dedent('''
    """A toy planner: the measured CoM held for N samples (a test's plugin)."""
    import numpy as np

    from core import planners
    from core.planner_stats import PlannerStats
    from core.types import PlanSegment


    class Toy:
        source = "toy"

        def __init__(self, spec):
            self.spec, self.stats, self.calls = spec, PlannerStats(), 0

        def __call__(self, s):
            self.calls += 1
            return PlanSegment(s.t, 0.02, np.repeat(s.eta[None], 5, 0),
                               np.repeat(s.mu[None], 5, 0), source="toy")

        def observe(self, s):
            pass

        def close(self):
            pass


    planners.register(planners.PlannerKind("toy", Toy, "holds the measured CoM",
                                           colour="tab:purple"))
''')


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy module written to a folder of its own and named in $EXO_DDPC_PLANNERS."""
    (tmp_path / "toy_planner.py").write_text(TOY)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(planners.PLUGINS_ENV, "toy_planner")
    planners.load_plugins(force=True)
    yield tmp_path
    planners.unregister("toy")
    sys.modules.pop("toy_planner", None)


def test_builtin_planners_and_their_order():
    assert planners.names()[:3] == ("nominal", "lip", "ddpc")
    assert not planners.kind("nominal").plans and planners.kind("ddpc").needs_model
    with pytest.raises(ConfigError, match=r"unknown controller 'mpc'; use one of \('nominal'"):
        planners.kind("mpc")
    with pytest.raises(ConfigError, match="needs the nominal gait"):
        planners.build("lip", planners.PlannerSpec())
    with pytest.raises(ConfigError, match="needs a data-driven model G"):
        planners.build("ddpc", planners.PlannerSpec(gait=object()))


def test_register_refuses_a_taken_or_bad_name():
    k = planners.kind("lip")
    with pytest.raises(ConfigError, match="already registered"):
        planners.register(planners.PlannerKind("lip", k.make, "another lip"))
    with pytest.raises(ConfigError, match="lower-case identifier"):
        planners.register(planners.PlannerKind("My-MPC", k.make, "bad name"))
    assert planners.kind("lip") is k


def test_a_missing_plugin_module_is_named(monkeypatch):
    monkeypatch.setenv(planners.PLUGINS_ENV, "no_such_planner_module")
    with pytest.raises(ConfigError, match=r"'no_such_planner_module'.*EXO_DDPC_PLANNERS"):
        planners.load_plugins(force=True)
    monkeypatch.delenv(planners.PLUGINS_ENV)
    planners.load_plugins(force=True)


def test_toy_planner_offered_by_the_cli(toy):
    from ddpc.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["walk", "--controller", "toy"]).controller == "toy"
    assert parser.parse_args(["planner", "--controller", "toy"]).controller == "toy"
    # a fresh process finds it through the environment alone (as the stack's nodes do)
    env = dict(os.environ, PYTHONPATH=f"{toy}{os.pathsep}{ROOT}")
    out = subprocess.run([sys.executable, "-m", "ddpc", "planner", "--help"], cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "{nominal,lip,ddpc,toy}" in out.stdout


def test_toy_planner_carried_by_the_schema(toy):
    from bridge.codec import MsgpackCodec

    codec = MsgpackCodec()
    seg = PlanSegment(1.0, 0.02, np.zeros((5, 6)), np.zeros((5, 4)), source="toy", seq=3)
    got = codec.decode_plan(codec.encode_plan(seg, "exo1", "b", 0.5), "exo1")
    assert got.segment.source == "toy" and got.segment.seq == 3
    bad = PlanSegment(1.0, 0.02, np.zeros((5, 6)), np.zeros((5, 4)), source="bogus")
    with pytest.raises(BridgeError, match="source 'bogus' not in"):
        codec.decode_plan(codec.encode_plan(bad, "exo1", "b", 0.5), "exo1")


def test_toy_planner_offered_by_the_console(toy, tmp_path):
    from console.app import ConsoleApp, ConsoleConfig
    from console.fake_backend import FakeBackend
    from console.session import ConsoleSession

    be = FakeBackend(speed=5.0, data_dir=tmp_path / "data")
    app = ConsoleApp(ConsoleSession(be), ConsoleConfig(port=18530))
    try:
        assert "toy" in app.hyper.controller.options
        app.hyper.controller.value = "toy"  # fires the dropdown's on_update, as a pick does
        assert "OK" in app.hyper.msg.content, app.hyper.msg.content
        wait_for(lambda: be.planner_status().controller == "toy", "the toy planner", 30.0)
    finally:
        app.close()
        be.close()


def test_toy_planner_run_by_eval_and_the_node(toy):
    from bridge.planner_adapter import HookPlanner
    from experiments.plots import colour_of
    from experiments.runs import RunSpec

    assert RunSpec("r1", controller="toy").controller == "toy"
    with pytest.raises(ConfigError, match="'bogus' is not one of"):
        RunSpec("r2", controller="bogus")
    assert colour_of("toy") == "tab:purple" and colour_of("ddpc") == "tab:orange"
    hook = planners.build("toy", planners.PlannerSpec(gait=object()))
    node_backend = HookPlanner(hook)
    assert node_backend.source == "toy"
