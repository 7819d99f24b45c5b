"""The real stack behind the console: the simulated exoskeleton node (a child process), the
planner node and the bridge client on one embedded, loopback-only Zenoh session.

The console reaches the device only through :class:`bridge.client.BridgeClient` (commands
with acknowledgements, the state and plan streams, node status). The planner node runs in
this process on a :class:`~console.planner_switch.SwitchingPlanner`, so an accepted G, a new
hyperparameter set or another controller is swapped in between two planning cycles.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from bridge.client import BridgeClient
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import free_port, listener, open_session
from console.backend import (
    CONTROLLERS,
    CollectProgress,
    DatasetInfo,
    HyperValue,
    ModelReport,
    PlannerStatus,
    ProfileInfo,
)
from console.hyper_map import apply_changes, flat_hyper
from console.planner_switch import SwitchingPlanner
from console.planners import PlannerFactory, default_factory
from console.sim_process import SimProcess
from console.stack_collect import CollectionRun, episode_meta
from console.stack_data import DataStore
from console.stack_profiles import ProfileBook
from core.errors import ConfigError, FaultError
from core.hyper import Hyperparameters
from core.types import ExoState, PlanSegment

STANDING = ("idle", "standing")


@dataclass(frozen=True)
class StackConfig:
    """How ``ddpc console`` runs the simulated stack."""

    data_dir: Path
    """Data folder (datasets, G snapshots, profiles, sessions)."""
    speed: float = 1.0
    """Simulation speed factor x real time [-]."""
    profile: str | None = None
    """Initial user profile (None: "default")."""
    device_id: str = "exo1"
    """Device id on the bridge [-]."""
    episode_s: float = 12.0
    """Walking time of each collection episode (device time) [s]."""
    step_duration: float = 1.0
    """Step duration of the device's gait [s] (fixed by the simulator)."""
    step_length: float = 0.12
    """Initial step length [m] (the simulator's default)."""
    start_timeout: float = 90.0
    """Wall time allowed for the device node to come up [s]."""

    def __post_init__(self) -> None:
        if not 0.1 <= self.speed <= 10.0:
            raise ConfigError(f"speed must lie in [0.1, 10] x real time, got {self.speed}")
        if not self.episode_s >= 5.0:
            raise ConfigError(f"episode_s must be >= 5 s of walking, got {self.episode_s}")


class StackBackend:
    """:class:`~console.backend.Backend` on the simulated exoskeleton and the planner."""

    def __init__(self, config: StackConfig, factory: PlannerFactory = default_factory) -> None:
        self.config = cfg = config
        self._lock = threading.RLock()
        self.store = DataStore(cfg.data_dir)
        self.profiles_book = ProfileBook(self.store.profiles_dir)
        self._profile = self.profiles_book.info(cfg.profile or "default", 0.0)
        self._factory = factory
        self._hyper = Hyperparameters()
        self._model_id = ""
        self._controller = "nominal"
        self._step_length = cfg.step_length
        port = free_port()
        self.session = open_session(listener(port))
        self.sim = SimProcess(cfg, port, self.profiles_book.path(self._profile))
        self.planner = SwitchingPlanner(self._build("nominal", self._hyper, None))
        self.node = PlannerNode(self.session, self.planner, PlannerNodeConfig(cfg.device_id))
        self.node.start()
        self.client = BridgeClient(self.session, cfg.device_id)
        self._states: deque[ExoState] = deque(maxlen=20000)
        self._plans: deque[PlanSegment] = deque(maxlen=5000)
        self._collect: CollectionRun | None = None
        self._stop = threading.Event()
        self._pump = threading.Thread(target=self._run_pump, name="stack-pump", daemon=True)
        self._pump.start()
        self.sim.wait_up(lambda: self.client.latest_state() is not None, cfg.start_timeout)

    # --- plumbing ------------------------------------------------------------------------
    def _run_pump(self) -> None:
        while not self._stop.wait(0.01):
            states = self.client.drain_states()
            plans = self.client.drain_plans()
            run = self._collect
            if run is not None and states:
                run.tap(states)
            with self._lock:
                self._states.extend(states)
                self._plans.extend(p.segment for p in plans)

    def _build(self, controller: str, hyper: Hyperparameters, model_id: str | None):
        model = self.store.load_model(model_id) if model_id else None
        profile = self.profiles_book.load(self._profile)
        return self._factory(controller, hyper, model, profile, self._step_length)

    def _send(self, kind: str, **kw) -> tuple[bool, str]:
        res = self.client.send(kind, **kw, timeout=5.0)
        return res.ok, res.message

    def _command(self, kind: str, **kw) -> str:
        ok, msg = self._send(kind, **kw)
        if not ok:
            raise FaultError(f"the device refused {kind}: {msg}")
        return msg

    def _mode(self) -> str:
        st = self.client.latest_state()
        return st.mode if st is not None else "idle"

    # --- streams -------------------------------------------------------------------------
    def latest_state(self) -> ExoState | None:
        return self.client.latest_state()

    def drain_states(self) -> list[ExoState]:
        with self._lock:
            out = list(self._states)
            self._states.clear()
        return out

    def latest_plan(self) -> PlanSegment | None:
        return self.client.latest_plan()

    def drain_plans(self) -> list[PlanSegment]:
        with self._lock:
            out = list(self._plans)
            self._plans.clear()
        return out

    def planner_status(self) -> PlannerStatus:
        st = self.client.status("planner")
        dev = self.client.status("device")
        info = st.info if st is not None else {}
        counters = st.counters if st is not None else {}
        dcount = dev.counters if dev is not None else {}
        stale = sum(v for k, v in dcount.items() if k.startswith("plan_rejected"))
        return PlannerStatus(
            controller=self.planner.source,
            solve_ms=float(info.get("solve_ms", 0.0)),
            solve_ms_max=float(info.get("solve_ms_max", 0.0)),
            plans=int(counters.get("plan_solved", 0)),
            stale=int(stale + dcount.get("ladder_to_nominal", 0)),
            failed=int(counters.get("solve_failed", 0)),
            model_id=self._model_id,
            alive=self.client.peer("planner").alive,
        )

    def mjcf_path(self) -> str:
        return self.profiles_book.mjcf_path(self._profile)

    # --- profile -------------------------------------------------------------------------
    def profiles(self) -> list[str]:
        return self.profiles_book.names()

    def active_profile(self) -> ProfileInfo:
        return self._profile

    def describe_profile(self, name: str) -> ProfileInfo:
        return self.profiles_book.info(name, 0.0)

    def apply_profile(self, name: str, payload_kg: float) -> ProfileInfo:
        with self._lock:
            if self._mode() not in STANDING or self._collect_running():
                raise FaultError("the profile can only change while the device stands; stop first")
            info = self.profiles_book.info(name, payload_kg)
            path = self.profiles_book.path(info)  # writes the payload variant if needed
            planner = self._factory(
                self._controller if self._controller != "ddpc" else "nominal",
                self._hyper, None, self.profiles_book.load(info), self._step_length,
            )  # fmt: skip
            self._command("profile", profile=str(path))
            self._profile = info
            self.planner.swap(planner)
            self._controller, self._model_id = planner.source, ""
            return info

    # --- data and model ------------------------------------------------------------------
    def _collect_running(self) -> bool:
        return self._collect is not None and self._collect.running

    def start_collect(self, step_lengths: Sequence[float]) -> None:
        with self._lock:
            if self._collect_running():
                raise FaultError("a collection is already running; wait for it to finish")
            st = self.client.latest_state()
            if st is None or st.mode not in STANDING or st.faults:
                raise FaultError("collection needs a standing device without faults")
            lengths = [float(s) for s in step_lengths]
            if not lengths or any(not 0.05 <= s <= 0.2 for s in lengths):
                raise ConfigError(f"step lengths must lie in [0.05, 0.20] m, got {lengths}")
            if self._controller != "nominal":
                raise ConfigError("collect with the nominal controller (tab Tuning), as the paper")
            profile = self.profiles_book.load(self._profile)
            cfg = self.config
            self._collect = CollectionRun(
                self._send, self.store, lengths, cfg.episode_s,
                lambda L: episode_meta(profile, L, cfg.step_duration, cfg.episode_s),
                wall_timeout=10 * cfg.episode_s / cfg.speed + 60,
            )  # fmt: skip

    def collect_progress(self) -> CollectProgress:
        run = self._collect
        return (
            run.progress if run is not None else CollectProgress(False, 0, 0, "no collection yet")
        )

    def datasets(self) -> list[DatasetInfo]:
        return self.store.datasets()

    def fit_model(self, dataset_ids: Sequence[str]) -> ModelReport:
        with self._lock:
            hyper = self._hyper
        return self.store.fit(list(dataset_ids), hyper)

    def accept_model(self, model_id: str) -> ModelReport:
        with self._lock:
            found = [m for m in self.store.models() if m.id == model_id]
            if not found:
                raise ConfigError(f"unknown G snapshot {model_id!r}")
            rep = found[0]
            if not rep.exciting:
                raise ConfigError(
                    f"G {model_id} is not persistently exciting (rank {rep.rank} < "
                    f"{rep.rank_required}); collect more varied data"
                )
            hyper = self._hyper.replace(t_ini=rep.T_ini, N=rep.N, T=rep.T)
            if self._controller == "ddpc":
                self.planner.swap(self._build("ddpc", hyper, model_id))
            self._hyper, self._model_id = hyper, model_id
            return replace(rep, active=True)

    def models(self) -> list[ModelReport]:
        return [replace(m, active=m.id == self._model_id) for m in self.store.models()]

    # --- hyperparameters and controller --------------------------------------------------
    def hyper(self) -> dict[str, HyperValue]:
        return flat_hyper(self._hyper)

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> dict[str, HyperValue]:
        with self._lock:
            hyper = apply_changes(self._hyper, changes)  # validates: ConfigError on failure
            model_id = self._model_id
            refit = model_id and (hyper.t_ini, hyper.N, hyper.T, hyper.dt) != (
                self._hyper.t_ini, self._hyper.N, self._hyper.T, self._hyper.dt)  # fmt: skip
            if refit:  # G depends on T, T_ini, N, dt: rebuild it from the same data first
                datasets = next(m for m in self.store.models() if m.id == model_id).datasets
                model_id = self.store.fit(list(datasets), hyper).id
            planner = self._build(self._controller, hyper, model_id or None)
            self.planner.swap(planner)
            self._hyper, self._model_id = hyper, model_id
            return flat_hyper(hyper)

    def set_controller(self, name: str) -> None:
        if name not in CONTROLLERS:
            raise ConfigError(f"unknown controller {name!r}; pick one of {CONTROLLERS}")
        with self._lock:
            if name == "ddpc" and not self._model_id:
                raise ConfigError("DDPC needs an accepted G: collect data and rebuild G first")
            self.planner.swap(self._build(name, self._hyper, self._model_id or None))
            self._controller = name

    # --- walking -------------------------------------------------------------------------
    def start_walk(self, step_length: float, step_duration: float) -> None:
        if abs(step_duration - self.config.step_duration) > 1e-9:
            raise ConfigError(
                f"the device's step duration is fixed at {self.config.step_duration:g} s; "
                "set the speed through the step length"
            )
        if self._collect_running():
            raise FaultError("a collection is running; wait for it to finish")
        with self._lock:
            if abs(step_length - self._step_length) > 1e-9:  # the planner's nominal gait too
                old = self._step_length
                self._step_length = float(step_length)
                try:
                    planner = self._build(self._controller, self._hyper, self._model_id or None)
                except Exception:
                    self._step_length = old
                    raise
                self.planner.swap(planner)
            self._command("set_step_length", value=float(step_length))  # collection changes it
        self._command("start")

    def stop_walk(self) -> None:
        self._command("stop")

    def push(self, force_n: float, duration_s: float) -> None:
        if not 0.0 < force_n <= 200.0 or not 0.0 < duration_s <= 2.0:
            raise ConfigError("push force must lie in (0, 200] N and duration in (0, 2] s")
        self._command("push", value=float(force_n), duration=float(duration_s))

    def estop(self) -> None:
        run = self._collect
        if run is not None:
            run.cancel()
        self._command("estop")

    def reset_faults(self) -> None:
        self._command("reset")

    def close(self) -> None:
        self._stop.set()
        self._pump.join(timeout=2.0)
        self.client.close()
        self.node.stop()
        self.sim.stop()
        self.session.close()
