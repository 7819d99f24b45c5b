"""Bezier curves of any degree on the phase interval [0, 1].

A curve of degree ``n`` in ``dim`` dimensions is a coefficient array ``alpha`` of shape
``(dim, n + 1)``: ``B(tau) = sum_k alpha[:, k] * C(n, k) * tau**k * (1 - tau)**(n - k)``.
The paper describes its gait with 7th-order curves in a time-based phase variable.
"""

from __future__ import annotations

from math import comb

import numpy as np

from core.errors import DataError


def bernstein_basis(tau: np.ndarray | float, degree: int) -> np.ndarray:
    """Bernstein basis values.

    Args:
        tau: Phase values [-], any shape ``S`` (not clipped: extrapolates outside [0, 1]).
        degree: Polynomial degree ``n >= 0``.

    Returns:
        Array of shape ``S + (degree + 1,)``.
    """
    if degree < 0:
        raise DataError(f"Bezier degree must be >= 0, got {degree}", degree=degree)
    t = np.asarray(tau, dtype=float)[..., None]
    k = np.arange(degree + 1)
    binom = np.array([comb(degree, int(i)) for i in k], dtype=float)
    return binom * t**k * (1.0 - t) ** (degree - k)


def _check_alpha(alpha: np.ndarray) -> np.ndarray:
    a = np.asarray(alpha, dtype=float)
    if a.ndim != 2 or a.shape[1] < 1:
        raise DataError(f"Bezier coefficients must have shape (dim, n+1), got {a.shape}")
    return a


def bezier_eval(alpha: np.ndarray, tau: np.ndarray | float) -> np.ndarray:
    """Evaluates a Bezier curve.

    Args:
        alpha: Coefficients, shape (dim, n+1).
        tau: Phase [-], scalar or shape (M,).

    Returns:
        Shape (dim,) for scalar tau, else (M, dim).
    """
    a = _check_alpha(alpha)
    return bernstein_basis(tau, a.shape[1] - 1) @ a.T


def bezier_derivative_coeffs(alpha: np.ndarray, order: int = 1) -> np.ndarray:
    """Coefficients of the ``order``-th derivative with respect to tau (degree drops by order)."""
    a = _check_alpha(alpha)
    for _ in range(order):
        n = a.shape[1] - 1
        if n == 0:
            return np.zeros((a.shape[0], 1))
        a = n * np.diff(a, axis=1)
    return a


def bezier_derivative(alpha: np.ndarray, tau: np.ndarray | float, order: int = 1) -> np.ndarray:
    """d^order B / d tau^order at ``tau`` (divide by t_d**order for time derivatives)."""
    return bezier_eval(bezier_derivative_coeffs(alpha, order), tau)


def bezier_fit(tau: np.ndarray, values: np.ndarray, degree: int) -> np.ndarray:
    """Least-squares Bezier fit.

    Args:
        tau: Sample phases [-], shape (M,), M >= degree + 1.
        values: Samples, shape (M, dim) or (M,).
        degree: Degree of the fitted curve.

    Returns:
        Coefficients of shape (dim, degree + 1).
    """
    t = np.asarray(tau, dtype=float).ravel()
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.shape[0] != t.shape[0]:
        raise DataError(f"bezier_fit: {t.shape[0]} phases but {v.shape[0]} samples")
    if t.shape[0] < degree + 1:
        raise DataError(
            f"bezier_fit: degree {degree} needs at least {degree + 1} samples, got {t.shape[0]}"
        )
    if not (np.isfinite(t).all() and np.isfinite(v).all()):
        raise DataError("bezier_fit: samples contain non-finite values")
    coeffs, *_ = np.linalg.lstsq(bernstein_basis(t, degree), v, rcond=None)
    return coeffs.T


def phase(t: float, t0: float, duration: float, clip: bool = True) -> float:
    """Time-based phase tau = (t - t0) / t_d of the paper (section IV-A).

    Args:
        t: Current time [s].
        t0: Time at the beginning of the domain (step) [s].
        duration: Desired step duration t_d [s], > 0.
        clip: Clip to [0, 1] (the step's phase freezes at 1 until touchdown).
    """
    if not duration > 0:
        raise DataError(f"step duration must be > 0 s, got {duration}", duration=duration)
    tau = (t - t0) / duration
    return min(max(tau, 0.0), 1.0) if clip else tau
