"""Block-Hankel matrices and the persistency-of-excitation check (paper section II-B).

For a signal ``w`` of ``T`` samples of dimension ``dim`` the block-Hankel matrix of depth ``L``
stacks ``L`` consecutive samples per column::

    H_L(w) = [[w_0,     w_1, ..., w_{T-L}],
              [w_1,     w_2, ..., w_{T-L+1}],
              ...
              [w_{L-1}, w_L, ..., w_{T-1}]]        shape (dim*L, T-L+1)

An input is persistently exciting of order ``L`` when ``H_L(u)`` has full row rank. The
fundamental lemma needs order ``L + n`` (``n`` the state dimension) for the data to span every
trajectory of length ``L``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import DataError, NotPersistentlyExciting

__all__ = [
    "ExcitationReport",
    "as_signal",
    "check_excitation",
    "estimate_order",
    "hankel_matrix",
    "numerical_rank",
]


def as_signal(w: object, name: str = "w", dim: int | None = None) -> np.ndarray:
    """Validates a sampled signal and returns it as a float (T, dim) array.

    Args:
        w: Samples, shape (T, dim) (a 1-D array is read as dim 1).
        name: Name used in error messages.
        dim: Required signal dimension, if any.

    Raises:
        DataError: Not 1-D/2-D, wrong dimension, empty or non-finite.
    """
    arr = np.asarray(w, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise DataError(
            f"{name} must be a non-empty (T, dim) array, got shape {arr.shape}", shape=arr.shape
        )
    if dim is not None and arr.shape[1] != dim:
        raise DataError(
            f"{name} must have {dim} columns (one per channel), got shape {arr.shape}",
            shape=arr.shape,
            expected_dim=dim,
        )
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise DataError(
            f"{name} contains NaN/inf (first at sample {bad[0]}, channel {bad[1]}); "
            "drop or repair those samples before building Hankel matrices",
            first_bad=tuple(int(b) for b in bad),
        )
    return arr


def hankel_matrix(w: object, depth: int) -> np.ndarray:
    """Block-Hankel matrix of depth ``depth`` of the signal ``w`` (paper section II-B).

    Args:
        w: Signal samples, shape (T, dim).
        depth: Number of block rows L (1 <= L <= T).

    Returns:
        A C-contiguous array of shape (dim*depth, T-depth+1); block row i holds w_i..w_{T-L+i}.

    Raises:
        DataError: Bad shape, non-finite values, or fewer samples than the depth.
    """
    arr = as_signal(w)
    T, dim = arr.shape
    if not isinstance(depth, int | np.integer) or depth < 1:
        raise DataError(f"Hankel depth must be a positive integer, got {depth!r}", depth=depth)
    if depth > T:
        raise DataError(
            f"Hankel depth {depth} exceeds the {T} samples available; collect more data "
            "or shorten T_ini + N",
            depth=depth,
            samples=T,
        )
    cols = T - depth + 1
    # windows[j] = w[j : j+depth] -> (cols, depth, dim); column j of H is its flattening.
    windows = np.lib.stride_tricks.sliding_window_view(arr, (depth, dim))[:, 0]
    return np.ascontiguousarray(windows.reshape(cols, depth * dim).T)


def numerical_rank(s: np.ndarray, shape: tuple[int, int], rtol: float | None = None) -> int:
    """Rank from singular values ``s`` of a matrix of ``shape`` (numpy's default tolerance)."""
    if s.size == 0 or s[0] == 0.0:
        return 0
    tol = (rtol if rtol is not None else max(shape) * np.finfo(float).eps) * s[0]
    return int(np.count_nonzero(s > tol))


@dataclass(frozen=True)
class ExcitationReport:
    """Outcome of a persistency-of-excitation check of an input signal."""

    rank: int
    """Numerical rank of the input Hankel matrix H_{L+n}(u) [-]."""
    required: int
    """Rank needed: m*(L+n), the row count of that matrix [-]."""
    depth: int
    """Trajectory length L = T_ini + N the data must span [samples]."""
    state_dim: int
    """State dimension n added to the order (estimated or given) [-]."""
    samples: int
    """Number of samples T in the data [-]."""
    columns: int
    """Columns T - (L+n) + 1 of the Hankel matrix [-]."""
    sigma_min_ratio: float
    """Smallest over largest singular value of H_{L+n}(u) [-] (0 when rank-deficient)."""

    @property
    def ok(self) -> bool:
        """Whether the input is persistently exciting of order L + n."""
        return self.rank >= self.required

    @property
    def min_samples(self) -> int:
        """Fewest samples for which full row rank is possible: (m+1)(L+n) - 1 [-]."""
        m = self.required // max(self.depth + self.state_dim, 1)
        return (m + 1) * (self.depth + self.state_dim) - 1

    def advice(self) -> str:
        """What to do when the check fails, in words."""
        tips = []
        if self.columns < self.required:
            tips.append(
                f"collect more data: {self.samples} samples give {self.columns} Hankel columns "
                f"but {self.required} are needed (at least {self.min_samples} samples)"
            )
        tips.append("excite the gait more (vary step length/width and timing between episodes)")
        tips.append("or shorten the horizon (smaller T_ini or N)")
        return "; ".join(tips)


def check_excitation(
    u: object,
    depth: int,
    state_dim: int | None = None,
    rtol: float | None = None,
    raise_on_failure: bool = True,
    y: object | None = None,
) -> ExcitationReport:
    """Checks that ``u`` is persistently exciting of order ``depth + state_dim``.

    Args:
        u: Input samples, shape (T, m).
        depth: Trajectory length L = T_ini + N to be spanned [samples].
        state_dim: State dimension n [-]; None: estimated from ``y`` with
            :func:`estimate_order` (depth L), or 0 without ``y``.
        rtol: Relative singular-value tolerance for the rank (default max(shape)*eps).
        raise_on_failure: Raise :class:`NotPersistentlyExciting` instead of returning a
            failing report.
        y: Output samples, shape (T, p), for the state-dimension estimate.

    Returns:
        The report (rank, required rank, sizes).

    Raises:
        NotPersistentlyExciting: The rank is short (if ``raise_on_failure``); the message
            holds the rank, the required rank and advice.
        DataError: Malformed input.
    """
    arr = as_signal(u, "u")
    if state_dim is None:
        state_dim = estimate_order(arr, y, depth, rtol) if y is not None else 0
    if state_dim < 0:
        raise DataError(f"state_dim must be >= 0, got {state_dim}", state_dim=state_dim)
    order = depth + state_dim
    T, m = arr.shape
    required = m * order
    if order > T:
        report = ExcitationReport(0, required, depth, state_dim, T, 0, 0.0)
    else:
        H = hankel_matrix(arr, order)
        s = np.linalg.svd(H, compute_uv=False)
        rank = numerical_rank(s, H.shape, rtol)
        ratio = float(s[-1] / s[0]) if rank == required and s[0] > 0 else 0.0
        report = ExcitationReport(rank, required, depth, state_dim, T, H.shape[1], ratio)
    if raise_on_failure and not report.ok:
        raise NotPersistentlyExciting(
            f"input is not persistently exciting of order {order} (L={depth} + n={state_dim}): "
            f"Hankel rank {report.rank} < required {required}; {report.advice()}",
            rank=report.rank,
            required=required,
            depth=depth,
            state_dim=state_dim,
            samples=T,
        )
    return report


def estimate_order(u: object, y: object, depth: int, rtol: float | None = None) -> int:
    """Estimates the state dimension n from input/output data.

    For an LTI system with persistently exciting input, rank H_L([u; y]) = m*L + n.

    Args:
        u: Input samples, shape (T, m).
        y: Output samples, shape (T, p).
        depth: Hankel depth L; it should exceed the lag of the system.
        rtol: Relative singular-value tolerance (default max(shape)*eps).

    Returns:
        The estimate of n (clipped at 0) [-]. Noisy data give a full-rank matrix, so the
        estimate then saturates at p*L: treat it as an upper bound.
    """
    ua = as_signal(u, "u")
    ya = as_signal(y, "y")
    if ua.shape[0] != ya.shape[0]:
        raise DataError(
            f"u and y must have the same number of samples, got {ua.shape[0]} and {ya.shape[0]}"
        )
    H = hankel_matrix(np.hstack([ua, ya]), depth)
    s = np.linalg.svd(H, compute_uv=False)
    return max(numerical_rank(s, H.shape, rtol) - ua.shape[1] * depth, 0)
