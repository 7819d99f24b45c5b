"""The real stack behind the console: the simulated exoskeleton node and the planner node
(two child processes) and the bridge client, on one embedded, loopback-only Zenoh session.

The console reaches both only through :class:`console.stack_link.DeviceLink` over
:class:`bridge.client.BridgeClient`: device commands confirmed by the device's own reports,
the state and plan streams, and planner settings confirmed by the planner's own status
(:class:`bridge.planner_host.ConfigurablePlanner` swaps an accepted G, a new hyperparameter
set or another controller in between two planning cycles). E-STOP and stop never take the
action lock: they cancel what runs and go straight to the device.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from bridge.client import BridgeClient
from bridge.limits import MAX_MESSAGE_BYTES
from bridge.planner_host import encode_hyper
from bridge.session import free_port, open_session
from bridge.staleness import BLOCKING_FAULTS
from console.backend import (
    CollectProgress,
    DatasetInfo,
    HyperValue,
    ModelReport,
    PlannerStatus,
    ProfileInfo,
    controllers,
    needs_g,
)
from console.nodes import console_session, planner_node, sim_node, stop_all
from console.session import fault_names
from console.stack_collect import CollectionRun, episode_meta
from console.stack_data import DataStore
from console.stack_link import STANDING, DeviceLink
from console.stack_profiles import ProfileBook
from core.errors import ConfigError, FaultError
from core.hyper import Hyperparameters
from core.hyper_fields import apply_changes, flat_hyper, hyper_digest, needs_new_g
from core.types import ExoState, PlanSegment
from sim.plant_names import DEFAULT_PLANT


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
    start_timeout: float = 240.0
    """Wall time allowed for the device node to come up [s]."""
    planner_timeout: float = 1.0
    """Planner heartbeat age after which the device stands and latches PLANNER_LOST [s].

    50 heartbeat periods: a loaded 2-core machine starves a process for 0.5 s (ages of
    0.500-0.503 s latched PLANNER_LOST at the former 0.5 s, issue 16; 470 ms seen at a load
    average of 8, tests/test_bridge_procs.py). Meanwhile the device's staleness ladder already
    drops a plan that runs out (last plan, then its own nominal gait), so a silent planner never
    drives the joints; the timeout only decides when the device stops to a stand."""
    build_timeout: float = 60.0
    """Wall time allowed for the planner to build and report a configuration [s]."""
    plant: str = DEFAULT_PLANT
    """The simulated plant: "realistic" or "ideal" (:mod:`sim.plant_presets`) [-]."""

    def __post_init__(self) -> None:
        if not 0.1 <= self.speed <= 10.0:
            raise ConfigError(f"speed must lie in [0.1, 10] x real time, got {self.speed}")
        if not 0.05 <= self.planner_timeout <= 5.0:
            raise ConfigError(
                f"planner_timeout must lie in [0.05, 5] s, got {self.planner_timeout}"
            )
        if not self.episode_s >= 5.0:
            raise ConfigError(f"episode_s must be >= 5 s of walking, got {self.episode_s}")


class StackBackend:
    """:class:`~console.backend.Backend` on the simulated exoskeleton and the planner."""

    def __init__(self, config: StackConfig) -> None:
        self.config = cfg = config
        self._lock = threading.RLock()  # long actions only; never the streams or the E-STOP
        self.store = DataStore(cfg.data_dir)
        self.profiles_book = ProfileBook(self.store.profiles_dir)
        self._profile = self.profiles_book.info(cfg.profile or "default", 0.0)
        self._hyper = Hyperparameters()
        self._model_id = ""
        self._controller = "nominal"
        self._step_length = cfg.step_length
        self._candidate = ""
        self._pending: dict[str, Hyperparameters] = {}  # candidate G -> the change it serves
        # Zenoh peers do not route for each other: a full mesh on loopback (the sim and the
        # planner listen, the planner connects to the sim, the console to both).
        sim_port, planner_port = free_port(), free_port()
        self.sim = sim_node(cfg, sim_port, self.profiles_book.path(self._profile))
        self.planner = planner_node(cfg, planner_port, sim_port)
        self.session = open_session(console_session(cfg.data_dir, (sim_port, planner_port)), 10.0)
        self.client = BridgeClient(self.session, cfg.device_id)
        self.link = DeviceLink(self.client)
        self._collect: CollectionRun | None = None
        try:
            self.planner.wait_up(lambda: self.client.peer("planner").alive, cfg.start_timeout)
            self.sim.wait_up(lambda: self.client.latest_state() is not None, cfg.start_timeout)
        except Exception:
            self.close()
            raise

    # --- plumbing ------------------------------------------------------------------------
    def _apply(
        self,
        controller: str,
        hyper: Hyperparameters,
        model_id: str,
        profile: ProfileInfo | None = None,
        step_length: float | None = None,
    ) -> None:
        """Sends the whole planner description; returns once the planner reports it in force."""
        profile = profile or self._profile
        length = self._step_length if step_length is None else step_length
        blob = b""  # G travels by content: the planner process may run on another machine
        if model_id:
            blob = self.store.folder.model_path(model_id).read_bytes()
            if len(blob) > MAX_MESSAGE_BYTES - 65536:
                raise ConfigError(f"G {model_id} has {len(blob) / 1e6:.1f} MB, more than one "
                                  f"bridge message carries ({MAX_MESSAGE_BYTES / 1e6:.1f} MB): "
                                  "fit it with a smaller T_ini or N")  # fmt: skip
        args = {
            "controller": controller, **encode_hyper(hyper), "model_id": model_id,
            **self.profiles_book.planner_args(profile), "step_length": float(length),
        }  # fmt: skip
        expect = (controller, model_id, hyper_digest(hyper))
        self.link.configure(expect, self.config.build_timeout, blob=blob, **args)

    def _settle(self, ticks: int = 500, timeout: float = 30.0) -> None:
        """Waits until ``ticks`` more device states arrived (the node runs again)."""
        mark = self.client.counters.get("state_rx") + ticks
        end = time.monotonic() + timeout
        while self.client.counters.get("state_rx") < mark:
            if time.monotonic() > end:
                raise FaultError(f"the device sent no states for {timeout:g} s after the command")
            time.sleep(0.02)

    # --- streams -------------------------------------------------------------------------
    def latest_state(self) -> ExoState | None:
        return self.client.latest_state()

    def drain_states(self) -> list[ExoState]:
        return self.link.drain_states()

    def latest_plan(self) -> PlanSegment | None:
        return self.client.latest_plan()

    def drain_plans(self) -> list[PlanSegment]:
        return self.link.drain_plans()

    def planner_status(self) -> PlannerStatus:
        st = self.client.status("planner")
        dev = self.client.status("device")
        info = st.info if st is not None else {}
        counters = st.counters if st is not None else {}
        dcount = dev.counters if dev is not None else {}
        stale = sum(v for k, v in dcount.items() if k.startswith("plan_rejected"))
        in_force = self.link.in_force()
        return PlannerStatus(
            controller=in_force.controller if in_force else info.get("controller", "?"),
            solve_ms=float(info.get("solve_ms", 0.0)),
            solve_ms_max=self.link.qp_max_ms,
            plans=int(counters.get("plan_solved", 0)),
            stale=int(stale + dcount.get("ladder_to_nominal", 0)),
            failed=int(counters.get("solve_failed", 0)),
            model_id=in_force.model_id if in_force else "",
            alive=self.client.peer("planner").alive,
            in_force=in_force,
        )

    def reset_qp_max(self) -> None:
        self.link.reset_qp_max()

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
            if self.link.mode() not in STANDING or self._collect_running():
                raise FaultError("the profile can only change while the device stands; stop first")
            info = self.profiles_book.info(name, payload_kg)
            controller = "nominal" if needs_g(self._controller) else self._controller
            # The device loads profiles by name only and adds the payload itself; it
            # rebuilds its model before it answers: seconds, more when loaded.
            self.link.command("profile", timeout=self.config.build_timeout, profile=info.name,
                              value=float(info.payload_kg))  # fmt: skip
            self._settle()  # the device rebuilt its model: let it hear the planner again
            self._apply(controller, self._hyper, "", profile=info)  # G was another user's
            self._profile, self._controller, self._model_id = info, controller, ""
            self._candidate, self._pending = "", {}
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
                self.link.send, self.store, lengths, cfg.episode_s,
                lambda L: episode_meta(profile, L, cfg.step_duration, cfg.episode_s),
                wall_timeout=10 * cfg.episode_s / cfg.speed + 60,
            )  # fmt: skip
            self.link.tap = self._collect.tap

    def collect_progress(self) -> CollectProgress:
        run = self._collect
        return (
            run.progress if run is not None else CollectProgress(False, 0, 0, "no collection yet")
        )

    def datasets(self) -> list[DatasetInfo]:
        return self.store.datasets()

    def fit_model(self, dataset_ids: Sequence[str], predictor: str = "pinv") -> ModelReport:
        with self._lock:
            hyper = self._hyper
            rep = self.store.fit(list(dataset_ids), hyper, predictor)
            self._candidate = rep.id
            return rep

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
            hyper = self._pending.get(model_id) or self._hyper.replace(
                t_ini=rep.T_ini, N=rep.N, T=rep.T, dt=rep.dt
            )
            self._apply(self._controller, hyper, model_id if needs_g(self._controller) else "")
            self._hyper, self._model_id = hyper, model_id
            self._candidate, self._pending = "", {}
            return replace(rep, active=True)

    def models(self) -> list[ModelReport]:
        return [replace(m, active=m.id == self._model_id) for m in self.store.models()]

    def model_file(self, model_id: str) -> Path | None:
        return self.store.snapshot_file(model_id)

    def import_model(self, path: Path) -> str:
        return self.store.import_snapshot(path)

    def candidate(self) -> ModelReport | None:
        found = [m for m in self.store.models() if m.id == self._candidate]
        return found[0] if found else None

    # --- hyperparameters and controller --------------------------------------------------
    def hyper(self) -> dict[str, HyperValue]:
        return flat_hyper(self._hyper)

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> dict[str, HyperValue] | ModelReport:
        with self._lock:
            hyper = apply_changes(self._hyper, changes)  # validates: ConfigError on failure
            if self._model_id and needs_new_g(self._hyper, hyper):
                # G depends on T, T_ini, N, dt: fit one from the same data, show it, and
                # apply the change only when the operator accepts it.
                datasets = next(m for m in self.store.models() if m.id == self._model_id).datasets
                rep = self.store.fit(list(datasets), hyper)
                self._candidate, self._pending = rep.id, {rep.id: hyper}
                return rep
            model_id = self._model_id if needs_g(self._controller) else ""
            self._apply(self._controller, hyper, model_id)
            self._hyper = hyper
            return flat_hyper(hyper)

    def set_controller(self, name: str) -> None:
        if name not in controllers():
            raise ConfigError(f"unknown controller {name!r}; pick one of {controllers()}")
        with self._lock:
            if needs_g(name) and not self._model_id:
                raise ConfigError(f"{name} needs an accepted G: collect data and rebuild G first")
            self._apply(name, self._hyper, self._model_id if needs_g(name) else "")
            self._controller = name

    # --- walking -------------------------------------------------------------------------
    def start_walk(self, step_length: float, step_duration: float) -> None:
        epoch = self.link.epoch  # a stop or E-STOP from now on cancels this start
        if abs(step_duration - self.config.step_duration) > 1e-9:
            raise ConfigError(
                f"the device's step duration is fixed at {self.config.step_duration:g} s; "
                "set the speed through the step length"
            )
        if self._collect_running():
            raise FaultError("a collection is running; wait for it to finish")
        with self._lock:
            if abs(step_length - self._step_length) > 1e-9:  # the planner's nominal gait too
                model_id = self._model_id if needs_g(self._controller) else ""
                self._apply(self._controller, self._hyper, model_id, step_length=step_length)
                self._step_length = float(step_length)
            self.link.check_epoch(epoch, "the start")
            self.link.command("set_step_length", value=float(step_length))
            self.link.start(epoch)

    def _cancel_collection(self) -> None:
        run = self._collect
        if run is not None:
            run.cancel()

    def stop_walk(self) -> None:
        self._cancel_collection()
        self.link.stop()

    def push(self, force_n: float, duration_s: float) -> None:
        if not 0.0 < force_n <= 200.0 or not 0.0 < duration_s <= 2.0:
            raise ConfigError("push force must lie in (0, 200] N and duration in (0, 2] s")
        st = self.client.latest_state()
        if st is None or st.mode not in ("walking", "standing") or st.faults & BLOCKING_FAULTS:
            mode = st.mode if st is not None else "unknown"
            faults = ", ".join(fault_names(st.faults)) if st is not None else ""
            raise FaultError(
                f"push refused: the device is {mode}{' with ' + faults if faults else ''}; "
                "push only while it walks or stands without a latched fault"
            )
        self.link.command("push", value=float(force_n), duration=float(duration_s))

    def estop(self) -> None:
        self._cancel_collection()
        self.link.estop()

    def reset_faults(self) -> None:
        self.link.command("reset")

    def close(self) -> None:
        """Ends both nodes (at once, within about a second) and the bridge."""
        self._cancel_collection()
        self.link.close()
        stop_all([self.sim, self.planner])
        self.client.close()
        self.session.close()
