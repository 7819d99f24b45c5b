"""Planner side of the layered controller: pure numerics, no files, sockets or simulator."""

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
from core.types import ETA_DIM, LEFT, MU_DIM, RIGHT, ExoState, Fault, PlanSegment

__all__ = [
    "ETA_DIM",
    "LEFT",
    "MU_DIM",
    "RIGHT",
    "BridgeError",
    "ConfigError",
    "DataError",
    "DdpcError",
    "ExoState",
    "Fault",
    "FaultError",
    "ModelError",
    "NotPersistentlyExciting",
    "PlanSegment",
    "SolverError",
]
