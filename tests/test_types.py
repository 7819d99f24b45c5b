"""The shared plan/state types and the exception tree."""

import numpy as np
import pytest

from core import DataError, DdpcError, NotPersistentlyExciting, PlanSegment


def _plan(n=5, dt=0.02, t0=1.0):
    eta = np.arange(n * 6, dtype=float).reshape(n, 6)
    mu = np.arange(n * 4, dtype=float).reshape(n, 4)
    return PlanSegment(t0=t0, dt=dt, eta=eta, mu=mu)


def test_plan_sample_interpolates_linearly_and_clamps():
    p = _plan()
    eta, mu = p.sample(1.0 + 0.5 * 0.02)
    np.testing.assert_allclose(eta, 0.5 * (p.eta[0] + p.eta[1]))
    np.testing.assert_allclose(mu, 0.5 * (p.mu[0] + p.mu[1]))
    np.testing.assert_array_equal(p.sample(0.0)[0], p.eta[0])
    np.testing.assert_array_equal(p.sample(9.0)[0], p.eta[-1])
    assert p.t_end == pytest.approx(1.08)
    assert p.covers(1.05) and not p.covers(1.09)


@pytest.mark.parametrize(
    "eta, mu, dt",
    [
        (np.zeros((5, 5)), np.zeros((5, 4)), 0.02),
        (np.zeros((5, 6)), np.zeros((4, 4)), 0.02),
        (np.full((5, 6), np.nan), np.zeros((5, 4)), 0.02),
        (np.zeros((5, 6)), np.zeros((5, 4)), 0.0),
    ],
)
def test_plan_rejects_bad_input(eta, mu, dt):
    with pytest.raises(DataError):
        PlanSegment(t0=0.0, dt=dt, eta=eta, mu=mu)


def test_errors_carry_diagnostics():
    err = NotPersistentlyExciting("rank too low", rank=3, required=5)
    assert isinstance(err, DdpcError) and isinstance(err, ValueError)
    assert err.rank == 3 and err.diagnostics == {"rank": 3, "required": 5}
    with pytest.raises(AttributeError):
        _ = err.missing


def test_cli_lists_bench(capsys):
    from ddpc.cli import main

    assert main(["bench", "--list"]) == 0


def test_plain_bench_leaves_out_the_long_soak(monkeypatch, capsys):
    import runpy

    from ddpc.cli import main

    ran: list[str] = []

    def fake_run_path(path: str, run_name: str) -> dict:
        ran.append(path.rsplit("bench_", 1)[1].removesuffix(".py"))
        return {"main": lambda quick, quiet: {}}

    monkeypatch.setattr(runpy, "run_path", fake_run_path)
    assert main(["bench", "--quick"]) == 0
    assert "soak" not in ran and {"core", "console", "replay"} <= set(ran)
    ran.clear()
    assert main(["bench", "soak", "--quick"]) == 0
    assert ran == ["soak"]
    assert main(["bench", "--list"]) == 0
    assert "soak (long: only when named)" in capsys.readouterr().out
