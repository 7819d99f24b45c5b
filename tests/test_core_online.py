"""Sliding-window online update of G equals a batch refit of the same window."""

import numpy as np
import pytest

from core import DataDrivenModel, DataError, NotPersistentlyExciting, OnlineModel
from core.synthetic import lip_walk_data, random_lti, simulate_lti


def _stream(T, extra, t_ini, horizon, seed, noise=1e-3):
    sys = random_lti(6, 4, 6, seed)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((T + extra, 4))
    y = simulate_lti(sys, u, rng.standard_normal(6)) + noise * rng.standard_normal((T + extra, 6))
    return u, y


@pytest.mark.parametrize(("T", "t_ini", "horizon"), [(400, 10, 20), (800, 20, 100)])
def test_online_equals_batch_refit(T, t_ini, horizon):
    extra = 150
    u, y = _stream(T, extra, t_ini, horizon, seed=5)
    online = OnlineModel(u[:T], y[:T], t_ini, horizon, refresh_every=0)
    for k in range(T, T + extra):
        online.update(u[k], y[k])
    batch = DataDrivenModel.fit(u[extra:], y[extra:], t_ini, horizon, lam=online.lam)
    rel = np.linalg.norm(online.G - batch.G) / np.linalg.norm(batch.G)
    assert rel < 1e-6
    wu, wy = online.window()
    np.testing.assert_array_equal(wu, u[extra:])
    np.testing.assert_array_equal(wy, y[extra:])
    snap = online.model()
    assert snap.method == "online" and snap.G.shape == batch.G.shape
    np.testing.assert_array_equal(snap.G, online.G)


def test_refresh_resets_to_exact_refit():
    u, y = _stream(400, 30, 10, 20, seed=6)
    online = OnlineModel(u[:400], y[:400], 10, 20, refresh_every=10)
    for k in range(400, 430):
        online.update(u[k], y[k])
    assert online.updates == 30
    batch = DataDrivenModel.fit(u[30:], y[30:], 10, 20, lam=online.lam)
    np.testing.assert_allclose(online.G, batch.G, atol=1e-10 * np.abs(batch.G).max())


def test_bad_update_is_rejected_and_leaves_the_model_unchanged():
    u, y = _stream(400, 0, 10, 20, seed=7)
    online = OnlineModel(u, y, 10, 20)
    before = np.array(online.G)
    with pytest.raises(DataError, match="update needs u_new"):
        online.update(np.zeros(3), np.zeros(6))
    with pytest.raises(DataError, match="NaN"):
        online.update(np.zeros(4), np.full(6, np.nan))
    np.testing.assert_array_equal(online.G, before)
    assert online.updates == 0


def test_noise_free_window_without_ridge_is_refused():
    sys = random_lti(3, 4, 6, 8)
    rng = np.random.default_rng(8)
    u = rng.standard_normal((400, 4))
    y = simulate_lti(sys, u, np.zeros(3))
    with pytest.raises(NotPersistentlyExciting, match="ridge"):
        OnlineModel(u, y, 10, 20, ridge=0.0)
    assert OnlineModel(u, y, 10, 20, ridge=1e-6).lam > 0


def test_online_equals_batch_on_ill_conditioned_walking_data():
    # LIP walking record at the hardware size, cond(Phi) about 6e5: the default exact refresh
    # every 50 updates bounds the drift (the last refresh was 40 updates ago)
    T, extra = 800, 140
    mu, eta = lip_walk_data(T + extra, 0.015, seed=2)
    online = OnlineModel(mu[:T], eta[:T], 20, 100)
    for k in range(T, T + extra):
        online.update(mu[k], eta[k])
    batch = DataDrivenModel.fit(mu[extra:], eta[extra:], 20, 100, lam=online.lam)
    assert np.linalg.norm(online.G - batch.G) / np.linalg.norm(batch.G) < 1e-6
