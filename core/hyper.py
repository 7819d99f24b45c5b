"""DDPC hyperparameters: one frozen, validated set per planner (paper sections III-B, IV-A)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError
from core.types import ETA_DIM, MU_DIM

__all__ = ["HARDWARE_SET", "PAPER_DEFAULTS", "Hyperparameters", "check_fit_fields"]

_INF = math.inf


def _as_weight(value: object, dim: int, name: str) -> tuple[tuple[float, ...], ...]:
    """A diagonal (dim,) or full (dim, dim) weight as a nested tuple, checked SPD."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == (dim,):
        arr = np.diag(arr)
    if arr.shape != (dim, dim):
        raise ConfigError(
            f"{name} must be a ({dim},) diagonal or a ({dim}, {dim}) matrix, got {arr.shape}",
            field=name,
        )
    if not np.isfinite(arr).all() or not np.allclose(arr, arr.T, rtol=0, atol=1e-12):
        raise ConfigError(f"{name} must be finite and symmetric", field=name)
    if np.linalg.eigvalsh(arr).min() <= 0:
        raise ConfigError(
            f"{name} must be positive definite (the QP of eq. 6 is strictly convex); "
            "raise its smallest weights",
            field=name,
        )
    return tuple(tuple(float(x) for x in row) for row in arr)


_UNITS = {
    "dt": "s",
    "control_period": "s",
    "planner_period": "s",
    "sole_length": "m",
    "sole_width": "m",
}


def check_positive_int(name: str, v: object) -> None:
    """Raises ConfigError unless ``v`` is an integer >= 1 (bools refused)."""
    if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < 1:
        raise ConfigError(f"{name} must be a positive integer, got {v!r}", field=name)


def check_positive(name: str, v: object) -> None:
    """Raises ConfigError unless ``v`` is a finite number > 0 (message with its unit)."""
    if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        unit = f" [{_UNITS[name]}]" if name in _UNITS else ""
        raise ConfigError(f"{name} must be finite and > 0{unit}, got {v!r}", field=name)


def check_ridge(v: object) -> None:
    """Raises ConfigError unless the relative ridge ``v`` is finite and >= 0."""
    if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
        raise ConfigError(f"ridge must be finite and >= 0, got {v!r}", field="ridge")


def check_fit_fields(T: object, t_ini: object, N: object, dt: object, ridge: object) -> None:
    """The rules of the fit's quantities (T, T_ini, N, dt, ridge), the same ones
    :class:`Hyperparameters` applies (``store.fitting.FitSpec`` uses them)."""
    for name, v in (("T", T), ("t_ini", t_ini), ("N", N)):
        check_positive_int(name, v)
    check_positive("dt", dt)
    check_ridge(ridge)


def _is_multiple(value: float, period: float) -> bool:
    ratio = value / period
    return abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1


@dataclass(frozen=True)
class Hyperparameters:
    """Hyperparameters of the data-driven model and the DDPC planner.

    Defaults are the paper's simulation set (T=400, T_ini=10, N=20, dt=0.02 s, replanned at
    100 Hz). Weights and limits are ours (the paper gives none). ``dataclasses.replace``
    re-validates, so ``hp.replace(N=30)`` either gives a valid set or raises ConfigError.
    """

    T: int = 400
    """Number of data samples in the Hankel matrices [samples]."""
    t_ini: int = 10
    """Past window T_ini used to fix the initial state [samples]."""
    N: int = 20
    """Prediction/control horizon [samples]."""
    dt: float = 0.02
    """Spacing of the data and plan samples [s]; a multiple of ``control_period``."""
    control_period: float = 0.001
    """Low-level control period (1 kHz) [s]."""
    planner_period: float = 0.01
    """Replanning period (100 Hz) [s]; a multiple of ``control_period``."""
    Q: tuple = (200.0, 200.0, 1.0, 200.0, 200.0, 1.0)
    """CoM tracking weight, (6,) diagonal or (6, 6) SPD, order of eta [1/m^2]."""
    R: tuple = (1.0, 1.0, 1.0, 1.0)
    """CoP tracking weight, (4,) diagonal or (4, 4) SPD, order of mu [1/m^2]."""
    terminal_weight: float = 1.0
    """Multiplier of Q on the last predicted CoM sample, a terminal cost that pulls the end
    of each plan to the reference (1: the plain eq. 6 cost) [-]."""
    sole_length: float = 0.30
    """Sole length along the foot x axis [m]."""
    sole_width: float = 0.14
    """Sole width along the foot y axis [m]."""
    cop_margin: float = 0.02
    """Margin kept between the CoP and the sole edge [m]."""
    com_lb: tuple = (-0.5, -0.5, -_INF, -0.5, -0.5, -_INF)
    """Lower CoM bounds relative to each foot, order of eta (-inf: none) [m]."""
    com_ub: tuple = (0.5, 0.5, _INF, 0.5, 0.5, _INF)
    """Upper CoM bounds relative to each foot, order of eta (inf: none) [m]."""
    com_soft: bool = True
    """Soft CoM bounds (slack variables, never infeasible); False makes them hard [-]."""
    com_slack_weight: float = 1e5
    """Quadratic penalty on CoM-bound violations when soft [1/m^2]."""
    com_bound_stride: int = 1
    """Apply the CoM bounds on every k-th predicted point from k=1 (k=0 is fixed by
    the past and never bounded) [samples]."""
    couple_cop: bool = True
    """Constrain mu_R - mu_L to the reference foot offset, so both CoP coordinates
    describe one point [-]."""
    move_block: int = 1
    """Hold each planned CoP for this many samples (1: no blocking) [samples]."""
    ridge: float = 1e-4
    """Relative ridge of the G fit (see core.model) [-] (1e-4: ``store.fitting.FitSpec``)."""
    solver: str = "osqp"
    """QP solver: "osqp" (default) or "daqp" (dense dual active set, optional extra) [-]."""
    osqp_scaling: int = 1
    """OSQP Ruiz scaling iterations (1 measured best on these dense condensed QPs) [-]."""
    check_termination: int = 5
    """OSQP convergence check interval [iterations]."""
    eps_abs: float = 1e-5
    """OSQP absolute tolerance [m]."""
    eps_rel: float = 1e-5
    """OSQP relative tolerance [-]."""
    max_iter: int = 4000
    """OSQP iteration limit [-]."""
    time_limit: float = 0.0
    """OSQP time limit per solve (0: none) [s]."""

    def __post_init__(self) -> None:
        for name in ("T", "t_ini", "N", "max_iter", "move_block", "com_bound_stride"):
            check_positive_int(name, getattr(self, name))
        for name in ("dt", "control_period", "planner_period", "sole_length", "sole_width"):
            check_positive(name, getattr(self, name))
        self._check_timing()
        self._check_data_size()
        object.__setattr__(self, "Q", _as_weight(self.Q, ETA_DIM, "Q"))
        object.__setattr__(self, "R", _as_weight(self.R, MU_DIM, "R"))
        self._check_limits()

    def _check_timing(self) -> None:
        if not _is_multiple(self.dt, self.control_period):
            raise ConfigError(
                f"dt={self.dt} s is not a multiple of the control period "
                f"{self.control_period} s; choose dt = k * {self.control_period}",
                field="dt",
            )
        if not _is_multiple(self.planner_period, self.control_period):
            raise ConfigError(
                f"planner_period={self.planner_period} s is not a multiple of the control "
                f"period {self.control_period} s",
                field="planner_period",
            )

    def _check_data_size(self) -> None:
        rows = (MU_DIM + ETA_DIM) * self.t_ini + MU_DIM * self.N
        cols = self.T - self.depth + 1
        if cols < rows:
            need = rows + self.depth - 1
            raise ConfigError(
                f"T={self.T} is too small for the Hankel depth L=T_ini+N={self.depth}: it gives "
                f"{max(cols, 0)} columns but the regressor [U_p; Y_p; U_f] has {rows} rows; "
                f"use T >= {need} or a shorter T_ini/N",
                field="T",
                required=need,
            )

    def _check_limits(self) -> None:
        if not (0 <= self.cop_margin < min(self.sole_length, self.sole_width) / 2):
            raise ConfigError(
                f"cop_margin={self.cop_margin} m must be >= 0 and below half the sole width",
                field="cop_margin",
            )
        lb, ub = np.asarray(self.com_lb, float), np.asarray(self.com_ub, float)
        if (
            lb.shape != (ETA_DIM,)
            or ub.shape != (ETA_DIM,)
            or np.isnan(lb).any()
            or (np.isnan(ub).any())
        ):
            raise ConfigError("com_lb and com_ub must be 6 numbers each (inf allowed)")
        if (lb >= ub).any():
            raise ConfigError(f"com_lb must be below com_ub, got {lb} and {ub}", field="com_lb")
        object.__setattr__(self, "com_lb", tuple(float(x) for x in lb))
        object.__setattr__(self, "com_ub", tuple(float(x) for x in ub))
        for name in ("com_slack_weight", "eps_abs", "eps_rel", "terminal_weight"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v}", field=name)
        check_ridge(self.ridge)
        if self.solver not in ("osqp", "daqp"):
            raise ConfigError(
                f"solver must be 'osqp' or 'daqp', got {self.solver!r}", field="solver"
            )
        if self.osqp_scaling < 0 or self.check_termination < 1:
            raise ConfigError("osqp_scaling must be >= 0 and check_termination >= 1")
        if not (math.isfinite(self.time_limit) and self.time_limit >= 0):
            raise ConfigError("time_limit must be >= 0 [s]", field="time_limit")
        if self.move_block > self.N:
            raise ConfigError(
                f"move_block={self.move_block} exceeds the horizon N={self.N}", field="move_block"
            )

    # ------------------------------------------------------------------ derived
    @property
    def depth(self) -> int:
        """Hankel depth L = T_ini + N [samples]."""
        return self.t_ini + self.N

    @property
    def ticks_per_sample(self) -> int:
        """Control ticks per data sample, dt / control_period [-]."""
        return round(self.dt / self.control_period)

    @property
    def Q_matrix(self) -> np.ndarray:
        """Q as a (6, 6) array [1/m^2]."""
        return np.array(self.Q)

    @property
    def horizon_weights(self) -> np.ndarray:
        """(N,) multiplier of Q per predicted sample (``terminal_weight`` on the last) [-]."""
        w = np.ones(self.N)
        w[-1] = self.terminal_weight
        return w

    @property
    def R_matrix(self) -> np.ndarray:
        """R as a (4, 4) array [1/m^2]."""
        return np.array(self.R)

    @property
    def cop_half_extent(self) -> tuple[float, float]:
        """Allowed CoP half-extent (x, y) around the sole centre [m]."""
        return (self.sole_length / 2 - self.cop_margin, self.sole_width / 2 - self.cop_margin)

    def replace(self, **changes: object) -> Hyperparameters:
        """A copy with ``changes`` applied, validated again."""
        return dataclasses.replace(self, **changes)


PAPER_DEFAULTS = Hyperparameters()
"""The paper's simulation set: T=400, T_ini=10, N=20, dt=0.02 s."""

HARDWARE_SET = Hyperparameters(T=800, t_ini=20, N=100, dt=0.015, move_block=5, com_bound_stride=5)
"""The paper's hardware set: T=800, T_ini=20, N=100, dt=0.015 s, with 5-sample move blocking
and CoM bounds on every 5th point so the QP fits the 10 ms planning period (the core
benchmark measures the plan quality this costs)."""
