"""Causal fit of G on closed-loop data (core.causal): exact structure, better Markov parameters."""

from __future__ import annotations

import numpy as np
import pytest

from core.causal import causal_from_gram, causality_violation
from core.errors import DataError
from core.model import gram_upper, split_hankel

T_INI, N, M, P = 4, 6, 2, 2


def _closed_loop(seed: int = 0, T: int = 3000):
    """Strictly proper LTI plant under state feedback u = -K x + small excitation, noisy y."""
    rng = np.random.default_rng(seed)
    A = np.array([[1.0, 0.05, 0.0], [0.3, 1.0, 0.02], [0.0, 0.0, 0.9]])
    B = np.array([[0.0, 0.0], [0.05, 0.01], [0.02, 0.08]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    K = np.array([[12.0, 4.0, 0.0], [0.0, 0.0, 1.0]])  # closed-loop |eig| <= 0.91
    x = np.zeros(3)
    u, y = np.empty((T, M)), np.empty((T, P))
    for k in range(T):
        y[k] = C @ x + 1e-3 * rng.normal(size=P)
        u[k] = -K @ x + 0.05 * rng.normal(size=M)
        x = A @ x + B @ u[k] + 1e-3 * rng.normal(size=3)
    return u, y


def _fits(u, y, lam_rel=1e-8):
    blocks = split_hankel(u, y, T_INI, N)
    phi, yf = blocks.W[: blocks.rows], blocks.W[blocks.rows :]
    gram = gram_upper(phi)
    lam = lam_rel * float(np.trace(gram)) / blocks.rows
    full = np.triu(gram) + np.triu(gram, 1).T + lam * np.eye(blocks.rows)
    plain = np.linalg.solve(full, phi @ yf.T).T
    return plain, causal_from_gram(gram, phi @ yf.T, lam, M, P, T_INI, N)


def test_causal_fit_drops_the_future_inputs_the_plain_fit_leans_on():
    u, y = _closed_loop()
    plain, causal = _fits(u, y)
    assert causality_violation(causal, M, P, T_INI, N) == 0.0
    # On closed-loop data the plain fit puts weight on inputs after each output.
    assert causality_violation(plain, M, P, T_INI, N) > 0.01


def test_each_block_row_is_the_ridge_regression_on_its_own_regressors():
    u, y = _closed_loop(2, T=800)
    blocks = split_hankel(u, y, T_INI, N)
    phi, yf = blocks.W[: blocks.rows], blocks.W[blocks.rows :]
    lam = 1e-6
    g = causal_from_gram(gram_upper(phi), phi @ yf.T, lam, M, P, T_INI, N)
    n_past = (M + P) * T_INI
    for k in (0, 3, N - 1):
        n = n_past + M * k
        X, Y = phi[:n], yf[P * k : P * (k + 1)]
        ref = np.linalg.solve(X @ X.T + lam * np.eye(n), X @ Y.T).T
        np.testing.assert_allclose(g[P * k : P * (k + 1), :n], ref, rtol=1e-8, atol=1e-10)
        assert not g[P * k : P * (k + 1), n:].any()


def test_feedthrough_keeps_the_own_sample_and_violation_counts_it():
    u, y = _closed_loop(1)
    blocks = split_hankel(u, y, T_INI, N)
    phi, yf = blocks.W[: blocks.rows], blocks.W[blocks.rows :]
    g = causal_from_gram(gram_upper(phi), phi @ yf.T, 1e-9, M, P, T_INI, N, feedthrough=True)
    n_past = (M + P) * T_INI
    assert causality_violation(g, M, P, T_INI, N, feedthrough=True) == 0.0
    assert np.abs(g[:P, n_past : n_past + M]).max() > 0  # mu_0 -> eta_0 allowed
    assert causality_violation(g, M, P, T_INI, N) > 0


def test_causal_fit_rejects_mismatched_shapes_and_singular_data():
    with pytest.raises(DataError, match="do not match"):
        causal_from_gram(np.eye(5), np.zeros((5, 12)), 0.0, M, P, T_INI, N)
    rows = (M + P) * T_INI + M * N
    with pytest.raises(DataError, match="not positive definite"):
        causal_from_gram(np.zeros((rows, rows)), np.zeros((rows, P * N)), 0.0, M, P, T_INI, N)
