"""Whole-body Newton-Raphson inverse kinematics on the floating-base Pinocchio model.

The residual reported (and checked against ``max_residual``) is the task error before the
last Newton step unless ``verify`` is set, which costs one more linearization.

Tasks (18 rows for the 18 generalized velocities, a square system):

* stance sole placement, 6D, LOCAL frame, error ``log6(M^-1 M_des)``;
* swing sole placement, 6D, same;
* CoM position, 3D, world frame;
* pelvis orientation, 3D, LOCAL frame of the free-flyer, error ``log3(R^T R_des)``.

The solver is warm-started from the previous solution and runs 1-2 iterations per control
tick; near the solution ``Jlog ~ I``, so ``J dq = e`` is a Newton step. The same Jacobian maps
the task velocities to ``qd_d``. Work arrays are allocated once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from core.errors import ConfigError, SolverError

LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class IKConfig:
    """Settings of the Newton-Raphson IK."""

    iterations: int = 1
    """Newton iterations per call [-] (warm-started at 1 kHz one is enough)."""
    tolerance: float = 1e-9
    """Stop early when the squared task error falls below this [m^2, rad^2]."""
    max_residual: float = 5e-2
    """Largest accepted task error norm [m, rad] (see ``verify`` for which error)."""
    max_step: float = 0.5
    """Largest accepted Newton step norm [rad, m]."""
    verify: bool = False
    """Re-linearize after the last step so that the residual is the final one (one more
    Jacobian evaluation); otherwise the residual is the error before the last step [-]."""

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ConfigError(f"IKConfig.iterations must be >= 1, got {self.iterations}")
        for name in ("tolerance", "max_residual", "max_step"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"IKConfig.{name} must be > 0")


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK call."""

    q: np.ndarray
    """(nq,) configuration in Pinocchio convention (the solver's own buffer: copy to keep)."""
    residual: float
    """Norm of the 18-D task error after the last iteration [m, rad mixed]."""
    iterations: int
    """Newton iterations done [-]."""


class WholeBodyIK:
    """Newton-Raphson IK with stance sole, swing sole, CoM and pelvis orientation tasks.

    Args:
        model: Pinocchio model with a free-flyer root (nv = 18).
        sole_frames: Frame names of the LEFT and RIGHT sole centres.
        config: Solver settings.
    """

    def __init__(self, model: pin.Model, sole_frames: tuple[str, str], config: IKConfig) -> None:
        if model.nv != 18:
            raise ConfigError(f"WholeBodyIK expects nv = 18 (free flyer + 12), got {model.nv}")
        self.model = model
        self.data = model.createData()
        self.cfg = config
        self.sole_ids = tuple(model.getFrameId(name) for name in sole_frames)
        for name, fid in zip(sole_frames, self.sole_ids, strict=True):
            if fid >= model.nframes:
                raise ConfigError(f"sole frame {name!r} is not in the Pinocchio model")
        self.q = pin.neutral(model)
        # Column-major like LAPACK and Pinocchio's Jacobians (fewer transposing copies).
        self.J = np.zeros((18, 18), order="F")
        self.J[15:18, 3:6] = np.eye(3)  # free-flyer angular velocity is in the pelvis frame
        self._rhs = np.zeros((18, 2), order="F")
        self.err = self._rhs[:, 0]
        """(18,) task error at the last linearization (the Newton right-hand side)."""
        self.vel = np.zeros(18)
        """(18,) generalized velocity of the last :meth:`velocities` / ``solve(v_tasks=...)``."""
        self._m33 = np.zeros((3, 3))
        self._rhs_v, self._rhs_cols = self._rhs[:, 1], (None, self._rhs[:, :1], self._rhs)
        d = self.data  # live references into the data, refreshed by every linearization
        self._oMf = tuple(d.oMf[i] for i in self.sole_ids)
        self._pelvis = d.oMi[1]
        self._com = d.com[0]

    def reset(self, q: np.ndarray) -> None:
        """Sets the warm start."""
        self.q[:] = q

    def _linearize(self, stance: int, M_st: pin.SE3, M_sw: pin.SE3, com, R_pelvis) -> float:
        """Fills J and err at self.q; returns the squared error norm."""
        model, data, J, err = self.model, self.data, self.J, self.err
        pin.computeJointJacobians(model, data, self.q)
        pin.updateFramePlacements(model, data)
        f_st, f_sw = self.sole_ids[stance], self.sole_ids[1 - stance]
        J[0:6] = pin.getFrameJacobian(model, data, f_st, LOCAL)
        J[6:12] = pin.getFrameJacobian(model, data, f_sw, LOCAL)
        J[12:15] = pin.jacobianCenterOfMass(model, data, False)
        err[0:6] = pin.log6(self._oMf[stance].actInv(M_st)).vector
        err[6:12] = pin.log6(self._oMf[1 - stance].actInv(M_sw)).vector
        np.subtract(com, self._com, out=err[12:15])
        err[15:18] = pin.log3(np.dot(self._pelvis.rotation.T, R_pelvis, out=self._m33))
        return float(err @ err)

    def solve(
        self,
        stance: int,
        M_stance: pin.SE3,
        M_swing: pin.SE3,
        com: np.ndarray,
        R_pelvis: np.ndarray,
        v_tasks: np.ndarray | None = None,
        iterations: int | None = None,
    ) -> IKResult:
        """Newton iterations from the warm start towards the targets (world frame).

        Args:
            stance, M_stance, M_swing, com, R_pelvis: The task targets.
            v_tasks: Optional (18,) task velocities (see :meth:`velocities`); when given,
                :attr:`vel` is solved with the same factorization as the first Newton step.
            iterations: Override of ``IKConfig.iterations`` for this call (e.g. to converge
                after the stance frame was re-anchored).

        Raises:
            SolverError: the step or the final residual is too large or not finite (the
                targets are out of reach or the Jacobian is singular).
        """
        cfg = self.cfg
        n_iter = cfg.iterations if iterations is None else iterations
        it = 0
        e2 = self._linearize(stance, M_stance, M_swing, com, R_pelvis)
        if v_tasks is not None:
            self._rhs_v[:] = v_tasks
        while it < n_iter and (e2 >= cfg.tolerance or (it == 0 and v_tasks is not None)):
            ncol = 2 if (it == 0 and v_tasks is not None) else 1
            _, _, x, info = _dgesv(self.J, self._rhs_cols[ncol])
            if info != 0:
                raise SolverError("IK Jacobian is singular (a leg is straight?)", info=info)
            dq = x[:, 0]
            if ncol == 2:
                self.vel[:] = x[:, 1]
            step = math.sqrt(float(dq @ dq))
            if not math.isfinite(step) or step > cfg.max_step:
                raise SolverError(
                    f"IK Newton step {step:.3g} exceeds {cfg.max_step}: targets out of reach",
                    step=step,
                )
            np.copyto(self.q, pin.integrate(self.model, self.q, dq))
            it += 1
            if it < n_iter or cfg.verify:
                e2 = self._linearize(stance, M_stance, M_swing, com, R_pelvis)
        residual = math.sqrt(e2)
        if not residual <= cfg.max_residual:
            raise SolverError(
                f"IK residual {residual:.3g} exceeds {cfg.max_residual}: targets unreachable",
                residual=residual,
            )
        return IKResult(q=self.q, residual=residual, iterations=it)

    def velocities(self, v_tasks: np.ndarray) -> np.ndarray:
        """Generalized velocity (18,) realising the task velocities at the last linearization.

        Args:
            v_tasks: (18,) stance sole twist (LOCAL), swing sole twist (LOCAL), CoM velocity
                (world), pelvis angular velocity (pelvis frame).
        """
        _, _, x, info = _dgesv(self.J, v_tasks)
        if info != 0:
            raise SolverError("IK Jacobian is singular", info=info)
        self.vel[:] = x
        return self.vel
