"""The data-driven model G: the fundamental lemma, fit routes, ridge and bad input."""

import numpy as np
import pytest

from core import ConfigError, DataDrivenModel, DataError, NotPersistentlyExciting
from core.synthetic import random_lti, simulate_lti


def _record(n, m, p, T, seed, noise=0.0):
    sys = random_lti(n, m, p, seed)
    rng = np.random.default_rng(seed + 100)
    u = rng.standard_normal((T, m))
    y = simulate_lti(sys, u, rng.standard_normal(n)) + noise * rng.standard_normal((T, p))
    return sys, u, y, rng


def _rel_err(model, sys, rng, t_ini, horizon):
    m, n = sys.B.shape[1], sys.A.shape[0]
    ut = rng.standard_normal((t_ini + horizon, m))
    yt = simulate_lti(sys, ut, rng.standard_normal(n))
    yp = model.predict(ut[:t_ini], yt[:t_ini], ut[t_ini:])
    return np.linalg.norm(yp - yt[t_ini:]) / np.linalg.norm(yt[t_ini:])


@pytest.mark.parametrize(
    ("n", "m", "p", "T", "t_ini", "horizon", "seed"),
    [
        (2, 1, 1, 120, 4, 8, 0),
        (4, 4, 6, 400, 10, 20, 1),
        (8, 2, 3, 500, 10, 20, 2),
        (6, 4, 6, 800, 20, 100, 3),
    ],
)
def test_fundamental_lemma_noise_free(n, m, p, T, t_ini, horizon, seed):
    sys, u, y, rng = _record(n, m, p, T, seed)
    model = DataDrivenModel.fit(u, y, t_ini, horizon)
    # Noise-free data make Phi rank-deficient: m*L + n, so the exact SVD route is taken.
    assert model.method == "svd"
    assert model.rank == m * (t_ini + horizon) + n
    assert model.G.shape == (p * horizon, (m + p) * t_ini + m * horizon)
    assert _rel_err(model, sys, rng, t_ini, horizon) < 1e-8


def test_cholesky_route_on_noisy_data_matches_svd():
    _sys, u, y, _rng = _record(4, 4, 6, 400, 7, noise=1e-3)
    fast = DataDrivenModel.fit(u, y, 10, 20)
    exact = DataDrivenModel.fit(u, y, 10, 20, method="svd")
    assert fast.method == "cholesky" and exact.method == "svd"
    assert fast.rank == exact.rank == 180
    np.testing.assert_allclose(fast.G, exact.G, rtol=0, atol=1e-6 * np.abs(exact.G).max())
    assert fast.cond == pytest.approx(exact.cond, rel=1e-3)


def test_forced_cholesky_on_rank_deficient_data_is_a_clear_error():
    _, u, y, _ = _record(3, 1, 2, 200, 5)
    with pytest.raises(ConfigError, match="ill-conditioned"):
        DataDrivenModel.fit(u, y, 5, 10, method="cholesky")
    # a ridge makes the Gram matrix definite again
    assert DataDrivenModel.fit(u, y, 5, 10, method="cholesky", ridge=1e-9).method == "cholesky"


def test_ridge_damps_and_biases_as_documented():
    _sys, u, y, _rng = _record(4, 2, 2, 300, 9, noise=1e-2)
    plain = DataDrivenModel.fit(u, y, 6, 10)
    ridged = DataDrivenModel.fit(u, y, 6, 10, ridge=1e-3)
    assert np.linalg.norm(ridged.G) < np.linalg.norm(plain.G)
    # ridge via explicit lambda gives the same result
    lam = 1e-3 * np.trace(np.triu(plain.gram_upper)) / plain.gram_upper.shape[0]
    np.testing.assert_allclose(DataDrivenModel.fit(u, y, 6, 10, lam=lam).G, ridged.G, atol=1e-12)
    # and SVD + ridge equals Cholesky + ridge
    svd = DataDrivenModel.fit(u, y, 6, 10, ridge=1e-3, method="svd")
    np.testing.assert_allclose(svd.G, ridged.G, atol=1e-9)


def test_blocks_of_g():
    _sys, u, y, _ = _record(3, 2, 2, 150, 11)
    model = DataDrivenModel.fit(u, y, 4, 6)
    assert model.G_past.shape == (12, 16) and model.G_u.shape == (12, 12)
    # strictly proper system: the first predicted output does not depend on mu_0
    np.testing.assert_allclose(model.G_u[:2, :2], 0.0, atol=1e-9)
    with pytest.raises(ValueError):
        model.G[0, 0] = 1.0  # read-only


@pytest.mark.parametrize(
    ("u", "y", "match", "exc"),
    [
        (np.zeros((100, 2)), np.zeros((99, 2)), "same number of samples", DataError),
        (np.full((100, 2), np.nan), np.zeros((100, 2)), "NaN/inf", DataError),
        (np.zeros((25, 2)), np.zeros((25, 2)), "16 Hankel columns", NotPersistentlyExciting),
    ],
)
def test_fit_rejects_bad_records(u, y, match, exc):
    with pytest.raises(exc, match=match):
        DataDrivenModel.fit(u, y, 4, 6)


def test_fit_rejects_unexciting_input():
    u = np.ones((200, 2))
    y = np.random.default_rng(0).standard_normal((200, 2))
    with pytest.raises(NotPersistentlyExciting, match="not persistently exciting"):
        DataDrivenModel.fit(u, y, 4, 6)


def test_fit_rejects_bad_settings():
    u = y = np.random.default_rng(0).standard_normal((200, 2))
    for kwargs, match in [
        ({"t_ini": 0}, "t_ini"),
        ({"ridge": -1.0}, "ridge"),
        ({"method": "qr"}, "method"),
    ]:
        args = {"t_ini": 4, "horizon": 6, **kwargs}
        with pytest.raises(ConfigError, match=match):
            DataDrivenModel.fit(u, y, **args)


def test_predict_checks_shapes():
    _, u, y, _ = _record(3, 2, 2, 150, 12)
    model = DataDrivenModel.fit(u, y, 4, 6)
    with pytest.raises(DataError, match="u_future"):
        model.predict(u[:4], y[:4], u[:5])
    with pytest.raises(DataError, match="NaN"):
        model.predict(u[:4], np.full((4, 2), np.inf), u[:6])


def test_gram_upper_matches_the_product_and_leaves_the_lower_triangle_zero():
    from core.lsq import gram_upper

    phi = np.random.default_rng(3).standard_normal((7, 20))
    g = gram_upper(phi)
    np.testing.assert_allclose(np.triu(g), np.triu(phi @ phi.T), rtol=1e-13)
    assert not np.tril(g, -1).any()  # solve_gram(lower_is_zero=True) relies on it
