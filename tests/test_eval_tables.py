"""Experiment summaries from raw results: exact table values, CSV/Markdown and figures."""

from __future__ import annotations

import csv

import pytest

from experiments import exp_push, exp_tracking
from experiments.common import EvalOptions
from experiments.report import mean_std, to_markdown


def _run(c, v, seed, fell, length, walked):
    return {"run_id": f"{c}_{seed}_{v}", "controller": c, "step_length": v, "fell": fell,
            "step_length_mean": length, "time_walked": walked, "qp_failures": 0,
            "qp_solve_ms_median": None, "tags": {"seed": seed}}


def test_tracking_summary_uses_the_runs_that_walked(tmp_path):
    runs = [_run("nominal", 0.15, 0, False, 0.149, 11.0),
            _run("nominal", 0.15, 1, False, 0.151, 11.0),
            _run("ddpc", 0.15, 0, False, 0.146, 11.0),
            _run("ddpc", 0.15, 1, True, 0.30, 4.0),  # a falling run's steps do not count
            {"run_id": "lip_x", "error": "G file missing"}]
    opts = EvalOptions(out=tmp_path, models=2)
    out = exp_tracking.summarize(opts, {"runs": runs, "wall_s": {}})
    rows = {r["controller"]: r for r in out["rows"]}
    assert rows["nominal"]["achieved_step_mean"] == pytest.approx(0.150)
    assert rows["nominal"]["achieved_step_std"] == pytest.approx(0.001)
    assert rows["ddpc"]["achieved_step_mean"] == pytest.approx(0.146)
    assert rows["ddpc"]["models_walked"] == 1 and rows["ddpc"]["falls"] == 1
    assert rows["ddpc"]["time_walked_mean"] == pytest.approx(7.5)
    # |achieved - desired| over the runs that walked, and the paired count against nominal.
    assert rows["nominal"]["abs_error_mm"] == pytest.approx(1.0)
    assert rows["ddpc"]["abs_error_mm"] == pytest.approx(4.0)
    assert rows["ddpc"]["closer_than_nominal"] == "0/1"
    assert rows["nominal"]["closer_than_nominal"] == "-"
    assert out["errors"] == ["lip_x: G file missing"]
    with open(tmp_path / "tracking.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["controller"] for r in table] == ["ddpc", "nominal"]
    assert (tmp_path / "fig6b_step_length.png").stat().st_size > 1000
    assert (tmp_path / "fig6c_time_to_fall.png").is_file()


def test_push_summary_counts_upright_models(tmp_path):
    runs = [{"run_id": f"{c}_{s}", "controller": c, "fell": fell, "time_walked": t,
             "qp_failures": 0, "tags": {"seed": s}}
            for c, s, fell, t in (("nominal", 0, False, 20.0), ("nominal", 1, True, 12.0),
                                  ("ddpc", 0, False, 20.0), ("ddpc", 1, False, 20.0))]
    out = exp_push.summarize(EvalOptions(out=tmp_path, duration=20.0), {"runs": runs,
                                                                        "wall_s": {}})
    rows = {r["controller"]: r for r in out["rows"]}
    assert rows["nominal"]["success_rate"] == 0.5 and rows["ddpc online"]["success_rate"] == 1.0
    assert rows["nominal"]["final_push_N"] == 23.0
    assert (tmp_path / "push.md").read_text().startswith("## Growing push")


def test_mean_std_and_markdown():
    assert mean_std([{"a": 1.0}, {"a": 3.0}, {"a": None}, {}], "a") == (2.0, 1.0, 2)
    md = to_markdown([{"x": 1.23456, "y": None}], ["x", "y"], digits=2)
    assert md.splitlines()[2] == "| 1.23 | - |"
