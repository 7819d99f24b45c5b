"""Planner side of the layered controller: pure numerics, no files, sockets or simulator."""

from core.ddpc import DDPCPlanner, plan_cost
from core.ddpc_hook import DdpcHook, OnlineSpec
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
from core.lip_hook import LipHook
from core.lip_mpc import LIPMPC, AnchorFrame, LIPConfig, lip_matrices, lip_state_from
from core.model import DataDrivenModel, ModelDiagnostics
from core.online import OnlineModel
from core.planner_stats import PlannerStats
from core.polygon import SoleGeometry, cop_bounds, horizon_cop_bounds
from core.result import PlanResult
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
    "DDPCPlanner",
    "DataDrivenModel",
    "DataError",
    "DdpcError",
    "DdpcHook",
    "ExcitationReport",
    "ExoState",
    "Fault",
    "FaultError",
    "Hyperparameters",
    "LIPConfig",
    "LipHook",
    "ModelDiagnostics",
    "ModelError",
    "NotPersistentlyExciting",
    "OnlineModel",
    "OnlineSpec",
    "PlanResult",
    "PlanSegment",
    "PlannerStats",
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
