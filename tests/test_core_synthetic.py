"""Synthetic systems: the periodic LIP walk and its Bezier reference."""

import math

import numpy as np

from core import LEFT, RIGHT
from core.synthetic import PeriodicLipGait, lip_walk_data


def test_periodic_lip_walk_satisfies_the_lip_and_is_continuous():
    g = PeriodicLipGait()
    t = np.linspace(0.01, 2.99, 300)
    com, _, foot = g.evaluate(t)
    h = 1e-5
    acc = (g.evaluate(t + h)[1] - g.evaluate(t - h)[1]) / (2 * h)
    w2 = 9.81 / g.z
    inside = np.abs(t - np.round(t)) > 2 * h  # away from the switches
    np.testing.assert_allclose(acc[inside], w2 * (com - foot)[inside], atol=1e-5)
    before, _, _ = g.evaluate(np.array([1.0 - 1e-9]))
    after, _, _ = g.evaluate(np.array([1.0]))
    np.testing.assert_allclose(before, after, atol=1e-8)


def test_bezier_reference_of_the_walk():
    g = PeriodicLipGait()
    ref = g.reference(degree=7)
    tau = np.linspace(0, 0.999, 50)
    com, _, foot = g.evaluate(tau * g.duration)
    np.testing.assert_allclose(ref.com(LEFT, tau)[:, :2], com - foot, atol=2e-5)
    # right stance mirrors y; the swing lands on the next foothold
    np.testing.assert_allclose(ref.com(RIGHT, 0.5)[:2], [0.0, -ref.com(LEFT, 0.5)[1]], atol=1e-9)
    np.testing.assert_allclose(ref.swing(LEFT, 1.0), [g.length, -g.width, 0.0], atol=1e-9)
    assert math.isclose(ref.swing(LEFT, 0.5)[2], 0.045, abs_tol=1e-9)


def test_lip_walk_data_is_bounded_and_consistent():
    mu, eta = lip_walk_data(500, 0.02, seed=1, noise=0.0)
    assert np.abs(eta[:, [0, 1, 3, 4]]).max() < 0.5
    # both frames describe one CoM and one CoP: constant foot offset (0, 0.2)
    np.testing.assert_allclose(eta[:, 3:5] - eta[:, 0:2], np.tile([0.0, 0.2], (500, 1)), atol=1e-12)
    np.testing.assert_allclose(mu[:, 2:] - mu[:, :2], np.tile([0.0, 0.2], (500, 1)), atol=1e-12)
