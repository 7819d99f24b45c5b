"""A fake :class:`~console.backend.Backend`: the toy walker paced to the wall clock.

For developing the console and testing it fast without MuJoCo, the planner or Zenoh. It
keeps the real backend's rules (profile changes only while standing, e-stop latched until
reset, DDPC only with an accepted G, hyperparameters validated before anything changes) and
fits G from its toy data with the same Hankel construction the planner uses. Its
hyperparameters are a :class:`core.hyper.Hyperparameters` (the one validator), edited through
the same page fields as the real stack (:mod:`core.hyper_fields`).
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from console.backend import (
    CollectProgress,
    DatasetInfo,
    HyperValue,
    ModelReport,
    PlannerInForce,
    PlannerStatus,
    ProfileInfo,
    controllers,
    needs_g,
)
from console.fake_model import fit_report
from console.fake_walker import ToyWalker, toy_mjcf
from core.errors import ConfigError, DataError, FaultError
from core.hyper import Hyperparameters
from core.hyper_fields import apply_changes, flat_hyper, hyper_digest, needs_new_g
from core.types import ExoState, Fault, PlanSegment
from sim.atomic import write_text_atomic

BLOCKING = Fault.FALL | Fault.ESTOP | Fault.PLANNER_LOST
"""Faults that refuse walking until a reset (as the device's)."""

PROFILES = {
    "adult-m-180": {"height [m]": 1.80, "mass [kg]": 80.0},
    "adult-f-165": {"height [m]": 1.65, "mass [kg]": 60.0},
    "teen-150": {"height [m]": 1.50, "mass [kg]": 45.0},
}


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
        self._hyper = Hyperparameters()
        self._candidate = ""
        self._pending: dict[str, Hyperparameters] = {}
        self._epoch = 0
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
        n, dt = self._hyper.N, self._hyper.dt
        ramp = np.linspace(0.0, 1.0, n)[:, None]
        eta = st.eta[None, :] + ramp * np.r_[0.01, 0, 0, 0.01, 0, 0][None, :]
        mu = np.repeat(st.mu[None, :], n, axis=0)
        src = self._controller
        seq = self._status.plans + 1
        self._plan = PlanSegment(st.t, dt, eta, mu, source=src, seq=seq, stamp=st.t)
        self._plans.append(self._plan)
        ms = (time.perf_counter() - t0) * 1e3 if src != "nominal" else 0.0
        model = self._active_model if needs_g(src) else ""
        self._status = replace(
            self._status,
            controller=src,
            solve_ms=ms,
            solve_ms_max=max(self._status.solve_ms_max, ms),
            plans=seq,
            model_id=model,
            in_force=PlannerInForce(seq, "applied", src, model, hyper_digest(self._hyper)),
        )

    def _confirm(self) -> None:
        """Replans at once after a configuration change (caller holds the lock), so the
        status reports it when the action returns, as the stack's planner confirms it."""
        if self._latest is not None:
            self._replan(self._latest)

    def _next_collect_walk(self) -> None:
        length = self._pending_walks.pop(0)
        self._record_dataset(length)
        done = self._collect.done + 1
        running = bool(self._pending_walks)
        msg = f"walk {done}/{self._collect.total} at {length:.2f} m recorded"
        total = self._collect.total
        self._collect = CollectProgress(running, done, total, msg, fraction=done / total)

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

    def fit_model(self, dataset_ids: Sequence[str], predictor: str = "pinv") -> ModelReport:
        if predictor != "pinv":
            raise ConfigError(f"the fake backend fits the pinv predictor only, not {predictor!r}")
        with self._lock:
            h = self._hyper
        return self._fit(dataset_ids, h)

    def _fit(self, dataset_ids: Sequence[str], h: Hyperparameters) -> ModelReport:
        with self._lock:
            chosen = [d for d in self._datasets if d[0].id in dataset_ids]
            if not chosen:
                raise ConfigError("pick at least one dataset to build G from (collect first)")
        u = np.concatenate([c[1] for c in chosen])
        y = np.concatenate([c[2] for c in chosen])
        rep = fit_report(u, y, h.T, h.t_ini, h.N)
        with self._lock:
            report = ModelReport(
                id=f"G{len(self._models) + 1:03d}",
                datasets=tuple(c[0].id for c in chosen),
                payload_kg=chosen[-1][0].payload_kg,
                T=h.T,
                T_ini=h.t_ini,
                N=h.N,
                dt=h.dt,
                **rep,
            )
            self._models.append(report)
            self._candidate = report.id
            return report

    def accept_model(self, model_id: str) -> ModelReport:
        with self._lock:
            found = [m for m in self._models if m.id == model_id]
            if not found:
                raise ConfigError(f"unknown G snapshot {model_id!r}")
            m = found[0]
            if not m.exciting:
                raise ConfigError(
                    f"G {model_id} is not persistently exciting (rank {m.rank} < "
                    f"{m.rank_required}); collect more varied data"
                )
            self._hyper = self._pending.get(model_id) or self._hyper.replace(
                T=m.T, t_ini=m.T_ini, N=m.N, dt=m.dt
            )
            self._active_model, self._candidate, self._pending = model_id, "", {}
            self._models = [replace(m, active=m.id == model_id) for m in self._models]
            return next(m for m in self._models if m.id == model_id)

    def models(self) -> list[ModelReport]:
        with self._lock:
            return list(self._models)

    def candidate(self) -> ModelReport | None:
        with self._lock:
            return next((m for m in self._models if m.id == self._candidate), None)

    def model_file(self, model_id: str) -> Path | None:
        """The toy G's report as a file, written once (its bytes, and hash, stay the same)."""
        with self._lock:
            found = [m for m in self._models if m.id == model_id]
        if not found:
            return None
        path = self._dir / "models" / f"{model_id}.json"
        if not path.is_file():
            d = asdict(replace(found[0], active=False))
            write_text_atomic(path, json.dumps({"kind": "fake_g", **d}, sort_keys=True))
        return path

    def import_model(self, path: Path) -> str:
        data = Path(path).read_bytes()
        with self._lock:
            ids = [m.id for m in self._models]
        for model_id in ids:
            own = self.model_file(model_id)
            if own is not None and own.read_bytes() == data:
                return model_id
        try:
            d = json.loads(data)
            assert d.pop("kind") == "fake_g"
            d["datasets"] = tuple(d["datasets"])
        except (ValueError, KeyError, AssertionError, UnicodeDecodeError) as exc:
            raise DataError(f"{path} is not a G snapshot of the fake backend") from exc
        with self._lock:
            rep = replace(ModelReport(**d), id=f"G{len(self._models) + 1:03d}")
            self._models.append(rep)
            return rep.id

    # --- hyperparameters -----------------------------------------------------------------
    def hyper(self) -> dict[str, HyperValue]:
        with self._lock:
            return flat_hyper(self._hyper)

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> dict[str, HyperValue] | ModelReport:
        with self._lock:
            candidate = apply_changes(self._hyper, changes)  # the one validator
            active = self._active_model
            if active and needs_new_g(self._hyper, candidate):
                datasets = next(m for m in self._models if m.id == active).datasets
            else:
                self._hyper = candidate
                self._confirm()
                return flat_hyper(candidate)
        rep = self._fit(datasets, candidate)
        with self._lock:
            self._pending = {rep.id: candidate}
        return rep

    def set_controller(self, name: str) -> None:
        if name not in controllers():
            raise ConfigError(f"unknown controller {name!r}; pick one of {controllers()}")
        with self._lock:
            if needs_g(name) and not self._active_model:
                raise ConfigError(f"{name} needs an accepted G: collect data and rebuild G first")
            self._controller = name
            self._confirm()

    def reset_qp_max(self) -> None:
        with self._lock:
            self._status = replace(self._status, solve_ms_max=0.0)

    # --- walking -------------------------------------------------------------------------
    def start_walk(self, step_length: float, step_duration: float) -> None:
        with self._lock:
            epoch = self._epoch
            if self._faults & BLOCKING:
                names = ", ".join(n for b, n in ((Fault.FALL, "FALL"), (Fault.ESTOP, "ESTOP"))
                                  if self._faults & b)  # fmt: skip
                raise FaultError(f"{names} latched: press *Reset faults* first")
            if self._collect.running:
                raise FaultError("a collection is running; wait for it to finish")
            self._walker.cmd.step_length = float(step_length)
            self._walker.cmd.step_duration = float(step_duration)
            self._walker.cmd.walking = True
        end = time.monotonic() + 5.0
        while self.latest_state() is None or self.latest_state().mode != "walking":
            if self._epoch != epoch:
                raise FaultError("stop or E-STOP pressed while starting: the device was stopped")
            if time.monotonic() > end:
                self.stop_walk()
                raise FaultError("the toy device did not walk within 5 s; it was stopped")
            time.sleep(0.005)

    def stop_walk(self) -> None:
        with self._lock:
            self._epoch += 1
            self._pending_walks = []
            if self._walker.state.mode == "walking":
                self._walker.request_stop()
            self._walker.cmd.walking = False

    def push(self, force_n: float, duration_s: float) -> None:
        with self._lock:
            st = self._latest
            if st is None or st.mode not in ("walking", "standing") or self._faults & BLOCKING:
                mode = st.mode if st is not None else "unknown"
                raise FaultError(
                    f"push refused: the device is {mode}; push only while it walks or stands "
                    "without a latched fault"
                )
            self._walker.push(-force_n * duration_s / 150.0)

    def estop(self) -> None:
        with self._lock:
            self._faults |= Fault.ESTOP
            self._pending_walks = []
            if self._collect.running:
                c = self._collect
                self._collect = replace(c, running=False, failed=True,
                                        message="collection cancelled by the E-STOP")  # fmt: skip
        self.stop_walk()

    def reset_faults(self) -> None:
        with self._lock:
            if self._walker.state.mode == "walking" and self._walker.cmd.walking:
                raise FaultError("reset refused while walking: stop, wait for standing, reset")
            self._faults = 0

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
