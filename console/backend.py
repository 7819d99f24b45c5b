"""What the console needs from the device and the planner: one small, swappable interface.

The console never reaches into the plant or the planner: everything goes through a
:class:`Backend`. :class:`console.fake_backend.FakeBackend` implements it with a toy walker
(for development and fast tests); :class:`console.stack_backend.StackBackend` implements it
on the real stack (simulated exoskeleton + planner over the Zenoh bridge).

All methods are thread-safe: Viser runs callbacks on a thread pool. Methods that are refused
raise an error from :mod:`core.errors` whose message says what was wrong and what to do.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

from core.hyper_fields import HyperValue as HyperValue  # the backends' value type
from core.types import ExoState, PlanSegment


def controllers() -> tuple[str, ...]:
    """Controller names the planner accepts: the planner registry's (:mod:`core.planners`)."""
    from core import planners

    return planners.names()


def needs_g(controller: str) -> bool:
    """Whether planner ``controller`` plans on an accepted G (ConfigError: unknown name)."""
    from core import planners

    return planners.kind(controller).needs_model




@dataclass(frozen=True)
class ProfileInfo:
    """A user profile as the console shows it."""

    name: str
    """Profile name (as listed by the device)."""
    params: Mapping[str, float | str] = field(default_factory=dict)
    """Displayed parameters, key with its unit, e.g. ``"height [m]"``."""
    payload_kg: float = 0.0
    """Payload carried on top of the profile [kg]."""


@dataclass(frozen=True)
class CollectProgress:
    """Progress of the data-collection walks."""

    running: bool
    """Whether a collection is under way."""
    done: int
    """Walks finished [-]."""
    total: int
    """Walks requested [-]."""
    message: str = ""
    """Last progress or error message."""
    failed: bool = False
    """Whether the last collection ended in an error."""
    fraction: float = 0.0
    """Share of the whole collection done, walking time included [-] (0..1)."""


@dataclass(frozen=True)
class DatasetInfo:
    """One recorded collection episode (input mu, output eta on the dt grid)."""

    id: str
    """Dataset identifier (unique in the data folder)."""
    step_length: float
    """Commanded step length of the walk [m]."""
    samples: int
    """Number of (mu, eta) samples [-]."""
    dt: float
    """Sample spacing [s]."""
    profile: str = ""
    """Profile the data were collected with."""
    payload_kg: float = 0.0
    """Payload during collection [kg]."""


@dataclass(frozen=True)
class ModelReport:
    """A fitted data-driven model G, before or after the operator accepts it."""

    id: str
    """Snapshot identifier."""
    datasets: tuple[str, ...]
    """Datasets the Hankel matrices were built from."""
    rank: int
    """Rank of the stacked Hankel matrix [U; Y] [-]."""
    rank_required: int
    """Rank persistency of excitation requires [-]."""
    cond: float
    """Condition number of [U_p; Y_p; U_f] [-]."""
    heldout_rmse: float
    """Held-out N-step prediction RMSE of eta [m]."""
    T: int
    """Samples used [-]."""
    T_ini: int
    """Initial window length [-]."""
    N: int
    """Prediction horizon [-]."""
    payload_kg: float = 0.0
    """Payload of the data it was built from [kg]."""
    active: bool = False
    """Whether the planner uses this G now."""
    dt: float = 0.02
    """Sample spacing of the fit [s]."""
    predictor: str = "pinv"
    """How G was estimated (:data:`core.predictors.PREDICTORS`) [-]."""
    noncausality: float = float("nan")
    """Non-causality ratio of G: share of its CoP weights after the CoM predicted [-]."""

    @property
    def exciting(self) -> bool:
        """Whether the data are persistently exciting (rank test passed)."""
        return self.rank >= self.rank_required


@dataclass(frozen=True)
class PlannerInForce:
    """What the planner itself reports running (the console's confirmation of a change)."""

    seq: int
    """Number of the last configuration request it took (0: its start-up one) [-]."""
    state: str
    """"building" (that request is being built), "applied" or "failed"."""
    controller: str
    """Controller in force."""
    model_id: str
    """G snapshot in force ("" for none)."""
    digest: str
    """Digest of the hyperparameters in force (core.hyper_fields.hyper_digest)."""
    error: str = ""
    """Why the last request failed ("" when it did not); the previous planner runs on."""


@dataclass(frozen=True)
class PlannerStatus:
    """The planner's health as last reported."""

    controller: str
    """Active controller (a name of :func:`controllers`)."""
    solve_ms: float
    """Last QP solve time [ms] (0 for the nominal controller)."""
    solve_ms_max: float
    """Largest solve time since start or the last :meth:`Backend.reset_qp_max` [ms]."""
    plans: int
    """Plans received [-]."""
    stale: int
    """Plans the device dropped or served stale [-]."""
    failed: int
    """Failed solves [-]."""
    model_id: str = ""
    """Active G snapshot (empty when none)."""
    alive: bool = True
    """Whether the planner heartbeat is fresh."""
    in_force: PlannerInForce | None = None
    """The planner's own report of what runs (None before its first status)."""


@runtime_checkable
class Backend(Protocol):
    """The device + planner as the console sees them."""

    # --- streams -------------------------------------------------------------------------
    def latest_state(self) -> ExoState | None:
        """The newest device state (None before the first one)."""

    def drain_states(self) -> list[ExoState]:
        """Every state received since the previous call, oldest first."""

    def latest_plan(self) -> PlanSegment | None:
        """The newest plan segment (None before the first one)."""

    def drain_plans(self) -> list[PlanSegment]:
        """Every plan received since the previous call, oldest first."""

    def planner_status(self) -> PlannerStatus:
        """The planner's health counters."""

    def mjcf_path(self) -> str:
        """Path of the MJCF file describing the device's kinematics (for the 3D view)."""

    # --- profile -------------------------------------------------------------------------
    def profiles(self) -> list[str]:
        """Names of the available user profiles."""

    def active_profile(self) -> ProfileInfo:
        """The profile (and payload) the device runs now."""

    def describe_profile(self, name: str) -> ProfileInfo:
        """Parameters of a profile (raises ConfigError for an unknown name)."""

    def apply_profile(self, name: str, payload_kg: float) -> ProfileInfo:
        """Switches profile/payload; refused (FaultError) unless the device stands."""

    # --- data and model ------------------------------------------------------------------
    def start_collect(self, step_lengths: Sequence[float]) -> None:
        """Starts the collection walks in the background (FaultError if busy or walking)."""

    def collect_progress(self) -> CollectProgress:
        """Progress of the current or last collection."""

    def datasets(self) -> list[DatasetInfo]:
        """Datasets in the data folder, oldest first."""

    def fit_model(self, dataset_ids: Sequence[str], predictor: str = "pinv") -> ModelReport:
        """Builds a candidate G from datasets with the current T, T_ini, N and the named
        predictor (not yet used)."""

    def accept_model(self, model_id: str) -> ModelReport:
        """Swaps the planner to G snapshot ``model_id`` between planning cycles."""

    def models(self) -> list[ModelReport]:
        """Every G snapshot (candidates and accepted), oldest first."""

    def candidate(self) -> ModelReport | None:
        """The G fitted last and not accepted since (None when there is none)."""

    def model_file(self, model_id: str) -> Path | None:
        """The file of G snapshot ``model_id`` (what a preset keeps), None when unknown."""

    def import_model(self, path: Path) -> str:
        """Makes a G snapshot file (a preset's) one of the backend's; returns its id (the
        existing one for the same bytes). DataError when it is not a G snapshot."""

    # --- hyperparameters and controller --------------------------------------------------
    def hyper(self) -> dict[str, HyperValue]:
        """The planner's current hyperparameters (flat names, see the hyper panel)."""

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> dict[str, HyperValue] | ModelReport:
        """Validates then applies ``changes`` atomically; ConfigError leaves all untouched.

        A change of T, T_ini, N or dt while a G is accepted applies nothing yet: it fits a new
        G for them and returns its report; accepting that G applies the change."""

    def set_controller(self, name: str) -> None:
        """Selects a planner of :func:`controllers` (ConfigError for one needing a G without an
        accepted G)."""

    # --- walking -------------------------------------------------------------------------
    def start_walk(self, step_length: float, step_duration: float) -> None:
        """Starts walking; returns once the device walks (FaultError saying why it does not:
        a latched fault, no valid plan, a stop or E-STOP pressed meanwhile)."""

    def stop_walk(self) -> None:
        """Controlled stop to a stand at the end of the current step (never waits for another
        action; cancels a collection and any start under way)."""

    def push(self, force_n: float, duration_s: float) -> None:
        """Pushes the torso along -x with ``force_n`` [N] for ``duration_s`` [s] (FaultError
        unless the device walks or stands without a latched fault)."""

    def estop(self) -> None:
        """Emergency stop: controlled stop to a stand, latched until :meth:`reset_faults`.

        Never waits for another action; cancels a collection and any start under way."""

    def reset_faults(self) -> None:
        """Clears latched faults (the e-stop included)."""

    def reset_qp_max(self) -> None:
        """Starts the largest-solve-time figure of :meth:`planner_status` over."""

    def close(self) -> None:
        """Stops everything the backend started."""
