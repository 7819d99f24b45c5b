"""Mosaic fit of G, held-out error and tuning on synthetic LTI data (exact answers)."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import DataError, NotPersistentlyExciting
from core.model import DataDrivenModel
from experiments.tuning import TuneGrid, grid_search
from sim.collect import Samples
from sim.dataset import Dataset, DatasetMeta
from store.fitting import FitSpec, fit_episodes, prediction_error, split_samples


def _lti(seed: int = 0, n: int = 4, m: int = 4, p: int = 6):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A *= 0.9 / np.abs(np.linalg.eigvals(A)).max()
    return A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))


def _episode(sys, T: int, seed: int, dt: float = 0.02, u=None) -> Samples:
    A, B, C, D = sys
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(T, B.shape[1])) if u is None else u
    x = rng.normal(size=A.shape[0])
    y = np.empty((T, C.shape[0]))
    for k in range(T):
        y[k] = C @ x + D @ u[k]
        x = A @ x + B @ u[k]
    return Samples(u=u, y=y, t=np.arange(T) * dt, stance=np.zeros(T, int), dt=dt,
                   source=f"ep{seed}")


def test_mosaic_fit_predicts_an_lti_system_exactly_on_held_out_data():
    sys = _lti()
    eps = [_episode(sys, 300, s) for s in (1, 2, 3)]
    rep = fit_episodes(eps, FitSpec(T=600, t_ini=6, N=8, ridge=0.0))
    assert rep.samples_per_episode == (200, 200, 200)
    assert rep.columns == 3 * (200 - 14 + 1)
    assert rep.input_rank == rep.input_rows == 4 * 14
    # 4 states: Y_p adds only 4 independent rows beyond the inputs.
    assert rep.phi_rank == 4 * 14 + 4
    assert rep.holdout is not None and rep.holdout.windows == 3 * (100 - 14 + 1)
    assert rep.holdout.rms < 1e-9 and rep.holdout.max_abs < 1e-8


def test_one_episode_gives_the_core_single_record_fit():
    sys = _lti(1)
    ep = _episode(sys, 400, 5)
    ours = fit_episodes([ep], FitSpec(T=300, t_ini=5, N=6, ridge=1e-6)).model
    core = DataDrivenModel.fit(ep.u[:300], ep.y[:300], 5, 6, ridge=1e-6)
    np.testing.assert_allclose(ours.G, core.G, rtol=0, atol=1e-9)


def test_noise_raises_held_out_error():
    sys = _lti(2)
    clean = [_episode(sys, 300, s) for s in (1, 2)]
    rng = np.random.default_rng(9)
    noisy = [Samples(e.u, e.y + rng.normal(scale=1e-3, size=e.y.shape), e.t, e.stance, e.dt)
             for e in clean]
    spec = FitSpec(T=400, t_ini=6, N=8, ridge=0.0)
    assert fit_episodes(clean, spec).holdout.rms < 1e-9
    assert 1e-4 < fit_episodes(noisy, spec).holdout.rms < 1e-2


def test_constant_cop_is_not_persistently_exciting():
    sys = _lti(3)
    u = np.tile([0.01, 0.02, -0.1, 0.03], (300, 1))
    eps = [_episode(sys, 300, s, u=u) for s in (1, 2)]
    with pytest.raises(NotPersistentlyExciting) as err:
        fit_episodes(eps, FitSpec(T=400, t_ini=5, N=5))
    assert err.value.required == 40 and err.value.rank < 40
    assert "not persistently exciting" in str(err.value)


def test_split_errors_name_the_problem():
    sys = _lti()
    a, b = _episode(sys, 100, 1), _episode(sys, 100, 2, dt=0.01)
    with pytest.raises(DataError, match="mixed dt"):
        split_samples([a, b], 100, 10)
    with pytest.raises(DataError, match="T=500 are needed"):
        split_samples([a], 500, 10)
    with pytest.raises(DataError, match=r"asks for dt=0\.03"):
        fit_episodes([a], FitSpec(T=80, t_ini=2, N=2, dt=0.03))
    with pytest.raises(DataError, match="underdetermined"):
        fit_episodes([a], FitSpec(T=60, t_ini=5, N=5))
    train, held = split_samples([a], 60, 10, holdout_after=1.6)  # 80 samples at 0.02 s
    assert train[0].n == 60 and held[0].n == 20
    with pytest.raises(DataError, match="overlaps"):
        split_samples([a], 60, 10, holdout_after=1.0)


def test_prediction_error_counts_windows():
    sys = _lti()
    ep = _episode(sys, 200, 1)
    model = fit_episodes([ep], FitSpec(T=150, t_ini=5, N=5, ridge=0.0)).model
    err = prediction_error(model, [ep.slice(150, 200), ep.slice(0, 5)])  # the second too short
    assert err.windows == 50 - 10 + 1


def _as_dataset(e: Samples, tick: float = 0.01) -> Dataset:
    """Ticks at 0.01 s whose every tick is one sample of ``e`` repeated (for resampling)."""
    n = e.n
    arrays = {"t": np.arange(n) * tick, "stance": np.zeros(n), "phase": np.zeros(n),
              "step_index": np.ones(n), "walking": np.ones(n), "mu": e.u, "eta": e.y}
    return Dataset(DatasetMeta(profile="synthetic", kind="collection", dt=tick), arrays)


def test_grid_search_ranks_the_true_order_first_and_reports_failures():
    sys = _lti(4)
    loaded = [(f"ep{s}", _as_dataset(_episode(sys, 900, s))) for s in (1, 2)]
    grid = TuneGrid(dt=(0.01,), T=(400, 600), t_ini=(1, 4), N=(5,), ridge=0.0)
    rows = grid_search(loaded, grid)
    ok = [r for r in rows if not r.error]
    assert len(rows) == 4 and len(ok) == 4
    # T_ini=1 cannot pin a 4-state system; T_ini=4 can: exact prediction ranks first.
    assert ok[0].t_ini == 4 and ok[0].score < 1e-9 and ok[-1].t_ini == 1
    assert {r.windows for r in rows} == {2 * (900 - 300 - 9 + 1)} | {2 * (900 - 300 - 6 + 1)}
    bad = grid_search(loaded, TuneGrid(dt=(0.01,), T=(40,), t_ini=(10,), N=(20,)))
    assert bad[0].error and bad[0].score == float("inf")


def test_cop_authority_of_a_g_fitted_on_lip_data_is_the_lips():
    from core.lip_mpc import lip_matrices
    from store.fitting import cop_authority

    dt, z, T = 0.02, 0.82, 900
    A, B = lip_matrices(z, dt)
    rng = np.random.default_rng(3)
    w = np.sqrt(9.81 / z)
    noise = rng.normal(scale=0.01, size=(T, 2))
    p_r = np.cumsum(rng.normal(scale=0.01, size=(T, 2)), axis=0)  # the right foot wanders
    p = np.empty((T, 2))  # CoP rel. the left foot (at the origin): stabilising + noise
    x = np.zeros((2, 2))
    y = np.empty((T, 6))
    for k in range(T):
        c = x[:, 0]
        y[k] = [c[0], c[1], z, c[0] - p_r[k, 0], c[1] - p_r[k, 1], z]
        p[k] = c + 1.5 * x[:, 1] / w + noise[k]
        for i in range(2):
            x[i] = A @ x[i] + B * p[k, i]
    u = np.hstack([p, p - p_r])
    ep = Samples(u=u, y=y, t=np.arange(T) * dt, stance=np.zeros(T, int), dt=dt)
    rep = fit_episodes([ep], FitSpec(T=600, t_ini=4, N=10, dt=dt, ridge=0.0))
    assert rep.holdout.rms < 1e-9
    a = cop_authority(rep.model, dt, z)
    assert a.lip == pytest.approx(0.01 * (1 - np.cosh(np.sqrt(9.81 / z) * 9 * dt)))
    # The CoP at the last horizon sample acts after it: G's last CoM has seen 9 held intervals.
    c = np.zeros(2)
    for _ in range(9):
        c = A @ c + B * 0.01
    assert a.g_x == pytest.approx(c[0], abs=1e-9) and a.g_y == pytest.approx(c[0], abs=1e-9)
    assert a.lip == pytest.approx(c[0], abs=1e-12)


def test_causal_fit_has_no_weight_on_later_cop_and_still_predicts_a_causal_system():
    from core.causal import causality_violation

    A, B, C, D = _lti(5)
    D[:] = 0.0  # strictly causal system: eta_k does not depend on mu_k
    eps = [_episode((A, B, C, D), 300, s) for s in (1, 2)]
    plain = fit_episodes(eps, FitSpec(T=400, t_ini=6, N=8, ridge=0.0))
    causal = fit_episodes(eps, FitSpec(T=400, t_ini=6, N=8, ridge=1e-10, predictor="causal"))
    assert causal.model.method == "causal"
    assert causality_violation(causal.model.G, 4, 6, 6, 8, feedthrough=True) == 0.0
    assert causal.noncausality == 0.0 and plain.noncausality > 0.0
    assert causal.holdout.rms < 1e-7 and plain.holdout.rms < 1e-9
