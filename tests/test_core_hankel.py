"""Hankel matrices and the persistency-of-excitation check."""

import numpy as np
import pytest

from core import DataError, NotPersistentlyExciting, check_excitation, estimate_order, hankel_matrix
from core.synthetic import random_lti, simulate_lti


def test_hankel_layout_matches_the_paper():
    w = np.arange(12.0).reshape(6, 2)  # w_k = (2k, 2k+1)
    H = hankel_matrix(w, 3)
    assert H.shape == (6, 4)
    # column j stacks w_j, w_{j+1}, w_{j+2}
    for j in range(4):
        np.testing.assert_array_equal(H[:, j], w[j : j + 3].ravel())
    assert H.flags.c_contiguous


def test_hankel_of_1d_signal_and_full_depth():
    H = hankel_matrix(np.array([1.0, 2.0, 3.0]), 3)
    np.testing.assert_array_equal(H, [[1.0], [2.0], [3.0]])


@pytest.mark.parametrize(
    ("w", "depth", "match"),
    [
        (np.zeros((5, 2)), 6, "exceeds the 5 samples"),
        (np.zeros((5, 2)), 0, "positive integer"),
        (np.array([[1.0, np.nan]] * 4), 2, "NaN/inf"),
        (np.zeros((2, 2, 2)), 1, r"\(T, dim\)"),
    ],
)
def test_hankel_rejects_bad_input(w, depth, match):
    with pytest.raises(DataError, match=match):
        hankel_matrix(w, depth)


def test_random_input_is_persistently_exciting_with_exact_rank():
    u = np.random.default_rng(0).standard_normal((200, 2))
    rep = check_excitation(u, depth=30, state_dim=4)
    assert rep.ok and rep.rank == rep.required == 2 * 34
    assert rep.columns == 200 - 34 + 1
    assert 0 < rep.sigma_min_ratio < 1


def test_too_few_samples_fails_with_advice():
    u = np.random.default_rng(1).standard_normal((60, 4))
    with pytest.raises(NotPersistentlyExciting) as err:
        check_excitation(u, depth=30)
    e = err.value
    assert e.rank == 31 and e.required == 120
    assert "collect more data" in str(e) and "shorten the horizon" in str(e)
    rep = check_excitation(u, depth=30, raise_on_failure=False)
    assert not rep.ok and rep.min_samples == 149


def test_constant_input_is_not_exciting():
    u = np.ones((300, 2))
    rep = check_excitation(u, depth=5, raise_on_failure=False)
    assert rep.rank == 1 and rep.required == 10 and not rep.ok
    assert rep.sigma_min_ratio == 0.0


def test_order_estimate_of_a_known_lti_system():
    sys = random_lti(5, 2, 3, seed=3)
    rng = np.random.default_rng(4)
    u = rng.standard_normal((400, 2))
    y = simulate_lti(sys, u, rng.standard_normal(5))
    assert estimate_order(u, y, depth=12) == 5


def test_excitation_with_estimated_state_dimension():
    sys = random_lti(4, 2, 2, seed=5)
    rng = np.random.default_rng(6)
    u = rng.standard_normal((300, 2))
    y = simulate_lti(sys, u, rng.standard_normal(4))
    rep = check_excitation(u, depth=20, y=y)
    assert rep.state_dim == 4 and rep.required == 2 * 24 and rep.ok
