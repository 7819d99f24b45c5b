"""Planner hooks in the closed loop: failures never reach the joints, the online rebuild runs
in the background, collect -> fit -> walk from files, and the experiment plumbing."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from core import ddpc_hook as hooks
from core.ddpc_hook import DdpcHook, OnlineSpec
from core.hyper import Hyperparameters
from core.planner_stats import PlannerStats
from core.result import PlanResult
from experiments.parallel import Task, run_tasks
from experiments.runs import RunSpec, build_exo, run_walk
from sim.gait_library import nominal_gait
from sim.walk_session import SessionConfig, walk_session


class ReferencePlanner:
    """Stands in for the QP: 'plans' the reference, or fails inside a time window."""

    def __init__(self, fail_from: float, fail_to: float) -> None:
        self.window = (fail_from, fail_to)

    def step(self, u_ini, y_ini, r_eta, r_mu, mu_lb, mu_ub, shift=1, stamp=0.0, **_):
        if self.window[0] <= stamp < self.window[1]:
            return PlanResult.failure("primal infeasible", r_eta.shape[0], 0.02, "ddpc",
                                      stamp=stamp)
        return PlanResult("solved", True, r_mu, r_eta, 0.0, 1, 1e-4, 1e-4, 0.0, 0.0, 0.0,
                          0.02, "ddpc", stamp)


def _exo_and_gait(length=0.15):
    exo = build_exo(RunSpec("t", step_length=length))
    return exo, nominal_gait(exo.controller_model, length, 1.0).reference


def test_injected_qp_failures_mid_walk_are_counted_and_survived():
    exo, gait = _exo_and_gait()
    # No G of its own (online, never rebuilt): the stand-in planner is the whole planner.
    # Planning from the first touchdown (~2.5 s), so that the failure window lies in it.
    hook = DdpcHook(gait, Hyperparameters(), online=OnlineSpec(collect_until=1e9),
                    active_from_step=1)
    hook.planner = ReferencePlanner(3.0, 3.8)  # 0.8 s of failures: the plan runs out
    submitted = []

    def spy(s):
        seg = hook(s)
        submitted.append((s.t, seg is not None, exo.plan_segment))
        return seg

    m = walk_session(exo, SessionConfig(duration=6.0), spy)
    assert not m.fell and m.time_walked == pytest.approx(6.0)
    assert hook.stats.failures == 80 and hook.stats.statuses == {"primal infeasible": 80}
    during = [(ok, seg) for t, ok, seg in submitted if 3.0 <= t < 3.8]
    assert not any(ok for ok, _ in during)
    # The last accepted plan stays with the controller, so nothing new reaches the joints.
    assert len({id(seg) for _, seg in during}) == 1
    stats = hook.stats.as_dict()
    assert stats["qp_failures"] == 80 and stats["qp_solves"] == len(hook.stats.solve_ms)


def test_online_rebuild_runs_in_the_background_and_swaps_in(monkeypatch):
    exo, gait = _exo_and_gait()
    release = threading.Event()
    real_fit = hooks.DataDrivenModel.fit

    def slow_fit(*a, **k):  # a rebuild that cannot finish until the test lets it
        release.wait(10.0)
        return real_fit(*a, **k)

    monkeypatch.setattr(hooks.DataDrivenModel, "fit", slow_fit)
    hp = Hyperparameters(T=250)
    hook = DdpcHook(gait, hp, online=OnlineSpec(collect_until=5.0, T=250, rebuild_every=1.5))
    seen = {"calls_while_rebuilding": 0, "swap_t": None}

    def spy(s):
        hook(s)
        if hook._job is not None and hook._job.is_alive():
            seen["calls_while_rebuilding"] += 1  # the call returned with the fit still running
            if seen["calls_while_rebuilding"] == 20:
                release.set()
        if hook.planner is not None and seen["swap_t"] is None:
            seen["swap_t"] = s.t
        return None  # watch the planner only; the nominal gait walks

    m = walk_session(exo, SessionConfig(duration=5.6), spy)
    hook.close()
    assert not m.fell
    assert seen["calls_while_rebuilding"] >= 20
    assert hook.stats.rebuilds == 1 and not hook.stats.rebuild_errors
    assert 5.2 <= seen["swap_t"] <= 5.6  # swapped only after the 20 cycles it ran beside
    assert hook.n_samples >= 250


def test_planner_stats_percentiles_are_exact():
    st = PlannerStats(solve_ms=[1.0, 2.0, 3.0, 4.0], cycle_ms=[2.0] * 4, failures=1)
    d = st.as_dict()
    assert d["qp_solve_ms_median"] == 2.5 and d["qp_solve_ms_p99"] == pytest.approx(3.97)
    assert d["qp_failures"] == 1 and d["planner_cycle_ms_max"] == 2.0
    assert PlannerStats().as_dict()["qp_solve_ms_median"] is None


@pytest.fixture(scope="module")
def g_file(tmp_path_factory):
    from ddpc.cli import main

    root = tmp_path_factory.mktemp("data")
    assert main(["collect", "--step-lengths", "0.10,0.14", "--duration", "8",
                 "--data", str(root)]) == 0
    out = root / "models" / "g.npz"
    assert main(["fit", "default", "--T", "300", "--data", str(root), "--out", str(out)]) == 0
    return out


def test_collect_fit_walk_round_trip_from_files(g_file, capsys):
    from ddpc.cli import main

    capsys.readouterr()
    assert main(["walk", "--controller", "ddpc", "--g-file", str(g_file), "--duration", "5",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["controller"] == "ddpc"
    # Plans start at the second touchdown (~3.5 s, core.reference.PERIODIC_FROM_STEP), one
    # QP per 10 ms: about 150 QPs in a 5 s walk.
    assert not out["fell"]
    assert 100 <= out["qp_solves"] <= 200 and out["qp_failures"] == 0
    assert out["qp_solve_ms_median"] > 0 and out["qp_solve_ms_p99"] >= out["qp_solve_ms_median"]


def test_run_walk_rejects_a_missing_g_file():
    from core.errors import DataError

    with pytest.raises(DataError, match="does not exist"):
        run_walk(RunSpec("x", controller="ddpc", g_file="/nonexistent/g.npz", duration=1.0))


def _square(x: int) -> dict:
    return {"x": x, "y": x * x}


def test_run_tasks_writes_raw_json_and_resumes(tmp_path):
    tasks = [Task(f"t{i}", _square, i) for i in range(3)]
    res = run_tasks(tasks, tmp_path, workers=1)
    assert [r["y"] for r in res.values()] == [0, 1, 4]
    assert json.loads((tmp_path / "t2.json").read_text())["y"] == 4
    (tmp_path / "t1.json").write_text(json.dumps({"x": 1, "y": -1}))  # a kept result
    again = run_tasks(tasks, tmp_path, workers=1)
    assert again["t1"]["y"] == -1


def test_run_specs_round_trip_and_build_the_mismatch():
    s = RunSpec("a", controller="lip", payloads=("bag:10:torso:-0.1,0,0.2",),
                push_impulse=(4.0, 0.2, -100.0), noise=0.002, com_offset_x=-0.05)
    assert RunSpec.from_dict(json.loads(json.dumps(s.as_dict()))) == s
    exo = build_exo(s)
    assert exo.model.total_mass == pytest.approx(exo.controller_model.total_mass + 10.0)
    f = exo.plant.pushes.force(4.1)
    np.testing.assert_allclose(f, [-100.0, 0.0, 0.0])
    from core.errors import ConfigError

    with pytest.raises(ConfigError):
        RunSpec("b", controller="mpc")


def test_ddpc_hook_plans_near_the_reference_in_nominal_walking(g_file):
    """Open loop (plans computed, not used): on the nominal walk they stay near the reference."""
    from core.reference import ddpc_reference
    from store.folder import DataStore

    snap = DataStore().load_snapshot(g_file)
    exo, gait = _exo_and_gait(0.12)
    hook = DdpcHook(gait, Hyperparameters(T=300), snap.model, active_from_step=2)
    dev = []

    def spy(s):
        seg = hook(s)
        if seg is not None:
            tau0 = max(0.0, s.phase + (seg.t0 + seg.dt - s.t))
            ref = ddpc_reference(gait, s.stance, tau0, 0.02, 20)
            j = 3 * s.stance
            dev.append(np.abs(seg.eta[1:11, j:j + 2] - ref.r_eta[:10, j:j + 2]).max())
        return None

    walk_session(exo, SessionConfig(duration=6.0), spy)
    assert len(dev) > 200 and np.median(dev) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("length", [0.10, 0.12, 0.15])
def test_ddpc_closed_loop_walks_11s(g_file, length):
    from store.folder import DataStore

    snap = DataStore().load_snapshot(g_file)
    exo, gait = _exo_and_gait(length)
    hook = DdpcHook(gait, Hyperparameters(T=300), snap.model)
    dev = []
    m = walk_session(exo, SessionConfig(duration=11.0), hook,
                     lambda s: (hook.observe(s), dev.append(exo.ctl.deviation.d.copy())))
    assert not m.fell and hook.stats.failures == 0 and hook.stats.solve_ms
    assert abs(m.step_length_mean - length) <= 0.005
    # The plans did reach the joints: the CoM target left the nominal by millimetres (4.6-5.0
    # mm with the excited collections of 890814a, 5+ mm before; exactly 0 without plans).
    assert np.abs(np.array(dev)).max() > 0.002


@pytest.mark.slow
def test_ddpc_walks_11s_on_a_randomized_model_from_the_cli(capsys):
    from ddpc.cli import main

    capsys.readouterr()
    assert main(["walk", "--controller", "ddpc", "--collect", "--step-length", "0.15",
                 "--duration", "11", "--model-seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["fell"] is False and out["time_walked"] == pytest.approx(11.0)
    assert out["qp_failures"] == 0 and out["qp_solves"] > 700
    # 1 cm, not 5 mm: this runs the CLI's default (realistic) plant, whose mean steps spread
    # 145-150 mm at 0.15 m under the nominal gait itself (tuning models 104-133, docs/plant.md);
    # seed 3 gave 144.6 mm on main 662e405
    assert abs(out["step_length_mean"] - 0.15) <= 0.01
