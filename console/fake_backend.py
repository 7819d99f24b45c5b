"""A fake :class:`~console.backend.Backend`: the toy walker paced to the wall clock.

For developing the console and testing it fast without MuJoCo, the planner or Zenoh. It
keeps the real backend's rules (profile changes only while standing, e-stop latched until
reset, DDPC only with an accepted G, hyperparameters validated before anything changes) and
fits G from its toy data with the same Hankel construction the planner uses.
"""

from __future__ import annotations

import tempfile
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from console.backend import (
    CONTROLLERS,
    CollectProgress,
    DatasetInfo,
    HyperValue,
    ModelReport,
    PlannerStatus,
    ProfileInfo,
)
from console.fake_model import fit_report
from console.fake_walker import ToyWalker, toy_mjcf
from core.errors import ConfigError, FaultError
from core.types import ExoState, Fault, PlanSegment

PROFILES = {
    "adult-m-180": {"height [m]": 1.80, "mass [kg]": 80.0},
    "adult-f-165": {"height [m]": 1.65, "mass [kg]": 60.0},
    "teen-150": {"height [m]": 1.50, "mass [kg]": 45.0},
}
DEFAULT_HYPER: dict[str, HyperValue] = {
    "T": 400,
    "T_ini": 10,
    "N": 20,
    "dt": 0.02,
    "Q": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "R": (0.1, 0.1, 0.1, 0.1),
    "cop_margin": 0.025,
    "com_box": 0.3,
}


def validate_hyper(h: Mapping[str, HyperValue]) -> None:
    """The fake's validation rules (a subset of the planner's); raises ConfigError."""
    for key in ("T", "T_ini", "N"):
        if not isinstance(h[key], int) or h[key] < 1:
            raise ConfigError(f"{key} must be a positive integer, got {h[key]!r}", field=key)
    if not 0.001 <= float(h["dt"]) <= 0.1:
        raise ConfigError(f"dt must lie in [0.001, 0.1] s, got {h['dt']}", field="dt")
    need = (4 + 1) * (int(h["T_ini"]) + int(h["N"])) + 6 * int(h["T_ini"])
    if int(h["T"]) < need:
        raise ConfigError(
            f"T={h['T']} is too short for T_ini={h['T_ini']}, N={h['N']}: the Hankel matrix "
            f"needs T >= {need} samples; raise T or lower N/T_ini",
            field="T",
        )
    for key, n in (("Q", 6), ("R", 4)):
        diag = tuple(h[key])  # type: ignore[arg-type]
        if len(diag) != n or min(diag) <= 0:
            raise ConfigError(f"{key} must be {n} positive numbers, got {diag}", field=key)


class FakeBackend:
    """Toy device + planner paced to the wall clock (``speed`` x real time)."""

    def __init__(self, speed: float = 1.0, rate_hz: float = 200.0, data_dir: Path | None = None):
        self._lock = threading.RLock()
        self._speed = float(speed)
        self._dt = 1.0 / rate_hz
        self._walker = ToyWalker()
        self._states: deque[ExoState] = deque(maxlen=20000)
        self._plans: deque[PlanSegment] = deque(maxlen=2000)
        self._plan: PlanSegment | None = None
        self._latest: ExoState | None = None
        self._faults = 0
        self._profile = ProfileInfo("adult-m-180", PROFILES["adult-m-180"], 0.0)
        self._hyper = dict(DEFAULT_HYPER)
        self._controller = "nominal"
        self._datasets: list[tuple[DatasetInfo, np.ndarray, np.ndarray]] = []
        self._models: list[ModelReport] = []
        self._active_model = ""
        self._collect = CollectProgress(False, 0, 0, "no collection yet")
        self._pending_walks: list[float] = []
        self._status = PlannerStatus("nominal", 0.0, 0.0, 0, 0, 0)
        self._dir = Path(data_dir or tempfile.mkdtemp(prefix="exo-fake-"))
        self._dir.mkdir(parents=True, exist_ok=True)
        self._mjcf = self._dir / "toy_exo.xml"
        self._mjcf.write_text(toy_mjcf())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-device", daemon=True)
        self._thread.start()

    # --- device loop ---------------------------------------------------------------------
    def _run(self) -> None:
        next_t = time.perf_counter()
        ticks = 0
        while not self._stop.is_set():
            with self._lock:
                self._tick(ticks)
            ticks += 1
            next_t += self._dt / self._speed
            time.sleep(max(0.0, next_t - time.perf_counter()))

    def _tick(self, ticks: int) -> None:
        w = self._walker
        if self._pending_walks and w.state.mode == "standing" and not w.cmd.walking:
            self._next_collect_walk()
        w.advance(self._dt)
        st = replace(w.state, faults=self._faults)
        if self._faults & Fault.ESTOP and st.mode == "walking":
            st.mode = "stopping"
        self._states.append(st)
        self._latest = st
        if ticks % 2 == 0:
            self._replan(st)

    def _replan(self, st: ExoState) -> None:
        t0 = time.perf_counter()
        n, dt = int(self._hyper["N"]), float(self._hyper["dt"])
        ramp = np.linspace(0.0, 1.0, n)[:, None]
        eta = st.eta[None, :] + ramp * np.r_[0.01, 0, 0, 0.01, 0, 0][None, :]
        mu = np.repeat(st.mu[None, :], n, axis=0)
        src = self._controller
        seq = self._status.plans + 1
        self._plan = PlanSegment(st.t, dt, eta, mu, source=src, seq=seq, stamp=st.t)
        self._plans.append(self._plan)
        ms = (time.perf_counter() - t0) * 1e3 if src != "nominal" else 0.0
        self._status = replace(
            self._status,
            controller=src,
            solve_ms=ms,
            solve_ms_max=max(self._status.solve_ms_max, ms),
            plans=seq,
            model_id=self._active_model,
        )

    def _next_collect_walk(self) -> None:
        length = self._pending_walks.pop(0)
        self._record_dataset(length)
        done = self._collect.done + 1
        running = bool(self._pending_walks)
        msg = f"walk {done}/{self._collect.total} at {length:.2f} m recorded"
        self._collect = CollectProgress(running, done, self._collect.total, msg)

    def _record_dataset(self, length: float) -> None:
        rng = np.random.default_rng(len(self._datasets))
        T = 600
        u = rng.normal(0.0, 0.01, (T, 4))
        a = np.array([[0.9, 0.05], [0.0, 0.8]])
        x = np.zeros(2)
        y = np.zeros((T, 6))
        c = np.array([[1.0, 0.0], [0.0, 1.0], [0.2, 0.1], [1.0, 0.3], [0.0, 0.8], [0.1, 0.2]])
        for k in range(T):
            x = a @ x + np.array([u[k, 0] + u[k, 2], u[k, 1] + u[k, 3]])
            y[k] = c @ x  # a 2nd-order LTI toy: exactly what the fundamental lemma needs
        info = DatasetInfo(
            f"ds{len(self._datasets) + 1:03d}-{length:.2f}m",
            length,
            T,
            0.02,
            self._profile.name,
            self._profile.payload_kg,
        )
        self._datasets.append((info, u, y))

    # --- streams -------------------------------------------------------------------------
    def latest_state(self) -> ExoState | None:
        with self._lock:
            return self._latest

    def drain_states(self) -> list[ExoState]:
        with self._lock:
            out = list(self._states)
            self._states.clear()
            return out

    def latest_plan(self) -> PlanSegment | None:
        with self._lock:
            return self._plan

    def drain_plans(self) -> list[PlanSegment]:
        with self._lock:
            out = list(self._plans)
            self._plans.clear()
            return out

    def planner_status(self) -> PlannerStatus:
        with self._lock:
            return self._status

    def mjcf_path(self) -> str:
        return str(self._mjcf)

    # --- profile -------------------------------------------------------------------------
    def profiles(self) -> list[str]:
        return list(PROFILES)

    def active_profile(self) -> ProfileInfo:
        with self._lock:
            return self._profile

    def describe_profile(self, name: str) -> ProfileInfo:
        if name not in PROFILES:
            raise ConfigError(f"unknown profile {name!r}; pick one of {list(PROFILES)}")
        return ProfileInfo(name, PROFILES[name], 0.0)

    def apply_profile(self, name: str, payload_kg: float) -> ProfileInfo:
        info = self.describe_profile(name)
        if not 0.0 <= payload_kg <= 60.0:
            raise ConfigError(f"payload must lie in [0, 60] kg, got {payload_kg}")
        with self._lock:
            if self._walker.state.mode != "standing" or self._walker.cmd.walking:
                raise FaultError("the profile can only change while the device stands; stop first")
            self._profile = replace(info, payload_kg=float(payload_kg))
            return self._profile

    # --- data and model ------------------------------------------------------------------
    def start_collect(self, step_lengths: Sequence[float]) -> None:
        with self._lock:
            if self._collect.running:
                raise FaultError("a collection is already running; wait for it to finish")
            if self._walker.cmd.walking or self._faults:
                raise FaultError("collection needs a standing device without faults")
            lengths = [float(s) for s in step_lengths]
            if not lengths or any(not 0.05 <= s <= 0.2 for s in lengths):
                raise ConfigError(f"step lengths must lie in [0.05, 0.20] m, got {lengths}")
            self._pending_walks = lengths
            self._collect = CollectProgress(True, 0, len(lengths), "collecting...")

    def collect_progress(self) -> CollectProgress:
        with self._lock:
            return self._collect

    def datasets(self) -> list[DatasetInfo]:
        with self._lock:
            return [d[0] for d in self._datasets]

    def fit_model(self, dataset_ids: Sequence[str]) -> ModelReport:
        with self._lock:
            chosen = [d for d in self._datasets if d[0].id in dataset_ids]
            if not chosen:
                raise ConfigError("pick at least one dataset to build G from (collect first)")
            h = dict(self._hyper)
        u = np.concatenate([c[1] for c in chosen])
        y = np.concatenate([c[2] for c in chosen])
        rep = fit_report(u, y, int(h["T"]), int(h["T_ini"]), int(h["N"]))
        with self._lock:
            report = ModelReport(
                id=f"G{len(self._models) + 1:03d}",
                datasets=tuple(c[0].id for c in chosen),
                payload_kg=chosen[-1][0].payload_kg,
                T=int(h["T"]),
                T_ini=int(h["T_ini"]),
                N=int(h["N"]),
                **rep,
            )
            self._models.append(report)
            return report

    def accept_model(self, model_id: str) -> ModelReport:
        with self._lock:
            found = [m for m in self._models if m.id == model_id]
            if not found:
                raise ConfigError(f"unknown G snapshot {model_id!r}")
            if not found[0].exciting:
                raise ConfigError(
                    f"G {model_id} is not persistently exciting (rank {found[0].rank} < "
                    f"{found[0].rank_required}); collect more varied data"
                )
            self._active_model = model_id
            self._models = [replace(m, active=m.id == model_id) for m in self._models]
            return next(m for m in self._models if m.id == model_id)

    def models(self) -> list[ModelReport]:
        with self._lock:
            return list(self._models)

    # --- hyperparameters -----------------------------------------------------------------
    def hyper(self) -> dict[str, HyperValue]:
        with self._lock:
            return dict(self._hyper)

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> dict[str, HyperValue]:
        with self._lock:
            unknown = set(changes) - set(self._hyper)
            if unknown:
                raise ConfigError(f"unknown hyperparameter(s) {sorted(unknown)}")
            candidate = {**self._hyper, **changes}
            validate_hyper(candidate)
            self._hyper = candidate
            return dict(candidate)

    def set_controller(self, name: str) -> None:
        if name not in CONTROLLERS:
            raise ConfigError(f"unknown controller {name!r}; pick one of {CONTROLLERS}")
        with self._lock:
            if name == "ddpc" and not self._active_model:
                raise ConfigError("DDPC needs an accepted G: collect data and rebuild G first")
            self._controller = name

    # --- walking -------------------------------------------------------------------------
    def start_walk(self, step_length: float, step_duration: float) -> None:
        with self._lock:
            if self._faults:
                raise FaultError("a fault is latched (e-stop?): reset faults before walking")
            if self._collect.running:
                raise FaultError("a collection is running; wait for it to finish")
            self._walker.cmd.step_length = float(step_length)
            self._walker.cmd.step_duration = float(step_duration)
            self._walker.cmd.walking = True

    def stop_walk(self) -> None:
        with self._lock:
            if self._walker.state.mode == "walking":
                self._walker.request_stop()
            self._walker.cmd.walking = False

    def push(self, force_n: float, duration_s: float) -> None:
        with self._lock:
            self._walker.push(-force_n * duration_s / 150.0)

    def estop(self) -> None:
        with self._lock:
            self._faults |= Fault.ESTOP
            self._pending_walks = []
            self.stop_walk()

    def reset_faults(self) -> None:
        with self._lock:
            self._faults = 0

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
