"""Planner side of the layered controller: pure numerics, no files, sockets or simulator."""

from core.ddpc import DDPCPlanner, plan_cost
from core.errors import (
    BridgeError,
    ConfigError,
    DataError,
    DdpcError,
    FaultError,
    ModelError,
    NotPersistentlyExciting,
    SolverError,
)
from core.hankel import ExcitationReport, check_excitation, estimate_order, hankel_matrix
from core.hyper import HARDWARE_SET, PAPER_DEFAULTS, Hyperparameters
from core.lip_mpc import LIPMPC, AnchorFrame, LIPConfig, lip_matrices, lip_state_from
from core.model import DataDrivenModel, ModelDiagnostics
from core.online import OnlineModel
from core.planner_loop import CycleOutcome, Planner
from core.polygon import SoleGeometry, cop_bounds, horizon_cop_bounds
from core.result import PlanResult
from core.sampler import GridSampler
from core.types import ETA_DIM, LEFT, MU_DIM, RIGHT, ExoState, Fault, PlanSegment

__all__ = [
    "ETA_DIM",
    "HARDWARE_SET",
    "LEFT",
    "LIPMPC",
    "MU_DIM",
    "PAPER_DEFAULTS",
    "RIGHT",
    "AnchorFrame",
    "BridgeError",
    "ConfigError",
    "CycleOutcome",
    "DDPCPlanner",
    "DataDrivenModel",
    "DataError",
    "DdpcError",
    "ExcitationReport",
    "ExoState",
    "Fault",
    "FaultError",
    "GridSampler",
    "Hyperparameters",
    "LIPConfig",
    "ModelDiagnostics",
    "ModelError",
    "NotPersistentlyExciting",
    "OnlineModel",
    "PlanResult",
    "PlanSegment",
    "Planner",
    "SoleGeometry",
    "SolverError",
    "check_excitation",
    "cop_bounds",
    "estimate_order",
    "hankel_matrix",
    "horizon_cop_bounds",
    "lip_matrices",
    "lip_state_from",
    "plan_cost",
]
