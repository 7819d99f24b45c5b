"""The console's operator actions and its poll loop, independent of the web page.

Every GUI callback calls one :class:`ConsoleSession` method. The long actions (profile
switch, collection start, G rebuild and accept, hyperparameters, controller, start) are
serialised by one lock, so concurrent clicks from several tabs are safe. E-STOP, stop, push
and reset never take that lock: they go straight to the backend, whatever else is running.
Actions never raise for a refused request (they return an :class:`ActionResult` saying why)
and are logged to Rerun as events.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from console.backend import Backend, HyperValue, ModelReport
from console.recorder import Recorder
from core.errors import DdpcError
from core.types import ExoState, Fault, PlanSegment

FAULT_NAMES = {
    Fault.FALL: "FALL",
    Fault.ESTOP: "ESTOP",
    Fault.PLANNER_LOST: "PLANNER_LOST",
    Fault.STALE_PLAN: "STALE_PLAN",
    Fault.NONFINITE: "NONFINITE",
    Fault.LIMIT: "LIMIT",
    Fault.QP_FAILURE: "QP_FAILURE",
}
"""Fault bit -> name shown in the status panel and the event log."""

FAULT_MEANING = {
    Fault.FALL: "the device fell",
    Fault.ESTOP: "the E-STOP was pressed",
    Fault.PLANNER_LOST: "the planner's heartbeat stopped",
    Fault.STALE_PLAN: "plans arrived too late and the device fell back to its nominal gait",
    Fault.NONFINITE: "a non-finite value was rejected",
    Fault.LIMIT: ("a torque limit saturated: the controller's clip for 50 ms or a drive's own "
                  "limit for 0.2 s (the walk asks more torque than the device delivers)"),
    Fault.QP_FAILURE: "the planner's QP failed",
}
"""Fault bit -> what it means, for the operator."""


def fault_names(bits: int) -> list[str]:
    """Names of the fault bits set in ``bits``."""
    return [name for bit, name in FAULT_NAMES.items() if bits & bit]


def fault_advice(bits: int, mode: str) -> str:
    """Which faults are latched, what they mean and what to press ("" when none)."""
    if not bits:
        return ""
    what = "; ".join(f"**{FAULT_NAMES[b]}** ({FAULT_MEANING[b]})" for b in FAULT_NAMES if bits & b)
    if mode in ("walking", "stopping", "estop"):  # estop: the E-STOP's stop is running
        todo = "wait until the device stands (or press *E-STOP*), then press *Reset faults*"
    elif mode == "fallen":
        todo = "press *Reset faults* to stand the device up again"
    else:
        todo = "press *Reset faults*, then start again"
    return f"Latched: {what}. To go on: {todo}."


@dataclass(frozen=True)
class ActionResult:
    """Outcome of an operator action."""

    ok: bool
    """Whether the backend did it."""
    message: str
    """What happened, or why it was refused and what to do."""
    value: Any = None
    """What the action returned (a ModelReport, the new hyperparameters...)."""
    at: float = 0.0
    """When it finished (monotonic clock) [s]."""


@dataclass(frozen=True)
class Snapshot:
    """What one poll saw: the newest state and plan."""

    state: ExoState | None
    """Newest device state."""
    plan: PlanSegment | None
    """Newest plan."""
    states: tuple[ExoState, ...]
    """Every state drained by this poll (oldest first)."""
    plans: tuple[PlanSegment, ...] = ()
    """Every plan drained by this poll (oldest first)."""


RECORD_EVERY_S = 0.25
"""Streams go to the recorder in batches of this much wall time [s]: a few large Rerun
chunks instead of one small one per refresh (the per-call cost dominated the console's CPU)."""


class ConsoleSession:
    """Operator actions on a backend, with Rerun logging of streams and events."""

    def __init__(
        self,
        backend: Backend,
        recorder: Recorder | None = None,
        record_every: float = RECORD_EVERY_S,
    ) -> None:
        self.backend = backend
        self.recorder = recorder
        self.record_every = record_every
        self._rec_states: list[ExoState] = []
        self._rec_plans: list[PlanSegment] = []
        self._rec_at = 0.0
        self._lock = threading.Lock()
        self._busy = ""
        self._faults = 0
        self.fault_edges = 0
        """Fault bits raised so far (each new latch counts one) [-]."""
        self.log: deque[str] = deque(maxlen=50)
        """Recent action outcomes, newest last (append-only from any thread; read a copy)."""

    @property
    def busy(self) -> str:
        """The long action running now ("" when none)."""
        return self._busy

    # --- poll loop -----------------------------------------------------------------------
    def poll(self) -> Snapshot:
        """Drains the backend's streams into the recorder and notes fault changes."""
        states = self.backend.drain_states()
        plans = self.backend.drain_plans()
        if self.recorder is not None:
            self._rec_states += states
            self._rec_plans += plans
            now = time.monotonic()
            if now - self._rec_at >= self.record_every:
                self.flush_recording()
                self._rec_at = now
        for st in states:
            if st.faults != self._faults:
                raised = fault_names(st.faults & ~self._faults)
                cleared = fault_names(self._faults & ~st.faults)
                self._faults = st.faults
                if raised:
                    self.fault_edges += len(raised)
                    self._event(f"fault raised: {', '.join(raised)} at t={st.t:.3f} s", "WARN")
                if cleared:
                    self._event(f"fault cleared: {', '.join(cleared)}", "INFO")
        return Snapshot(
            self.backend.latest_state(), self.backend.latest_plan(), tuple(states), tuple(plans)
        )

    def flush_recording(self) -> None:
        """Hands what :meth:`poll` gathered to the recorder (the poll thread; at shutdown)."""
        if self.recorder is not None and (self._rec_states or self._rec_plans):
            states, plans = self._rec_states, self._rec_plans
            self._rec_states, self._rec_plans = [], []
            self.recorder.submit(states, plans, self.backend.planner_status())

    # --- actions -------------------------------------------------------------------------
    def _event(self, text: str, level: str = "INFO") -> None:
        self.log.append(text)
        if self.recorder is not None:
            self.recorder.event(text, level)

    def _run(self, what: str, fn: Callable[[], Any], done: Callable[[Any], str]) -> ActionResult:
        try:
            value = fn()
        except DdpcError as exc:
            self._event(f"{what} refused: {exc.message}", "WARN")
            return ActionResult(False, exc.message, at=time.monotonic())
        msg = done(value)
        self._event(msg)
        return ActionResult(True, msg, value, at=time.monotonic())

    def _do(self, what: str, fn: Callable[[], Any], done: Callable[[Any], str]) -> ActionResult:
        """A long action: one at a time (the others wait for it)."""
        with self._lock:
            self._busy = what
            try:
                return self._run(what, fn, done)
            finally:
                self._busy = ""

    def apply_profile(self, name: str, payload_kg: float) -> ActionResult:
        """Switches the user profile and payload (the device must stand)."""
        return self._do(
            "profile change",
            lambda: self.backend.apply_profile(name, payload_kg),
            lambda p: f"profile {p.name} applied with payload {p.payload_kg:.1f} kg",
        )

    def start_collect(self, step_lengths: Sequence[float]) -> ActionResult:
        """Starts the data-collection walks."""
        lengths = [float(s) for s in step_lengths]
        return self._do(
            "collection",
            lambda: self.backend.start_collect(lengths),
            lambda _: f"collection started: {len(lengths)} walks at {lengths} m",
        )

    def fit_model(self, dataset_ids: Sequence[str], predictor: str = "pinv") -> ActionResult:
        """Builds a candidate G from datasets with a predictor (shown before it is accepted)."""
        return self._do(
            "G rebuild",
            lambda: self.backend.fit_model(list(dataset_ids), predictor),
            lambda m: f"G rebuilt: {describe_model(m)}",
        )

    def accept_model(self, model_id: str) -> ActionResult:
        """Swaps the planner to a G snapshot (confirmed by the planner)."""
        return self._do(
            "G accept",
            lambda: self.backend.accept_model(model_id),
            lambda m: f"G {m.id} accepted: the planner runs it",
        )

    def set_hyper(self, changes: Mapping[str, HyperValue]) -> ActionResult:
        """Validates and applies hyperparameter changes atomically (confirmed by the planner);
        a change that needs a new G fits one and waits for the operator's accept."""

        def done(value: Any) -> str:
            listed = ", ".join(f"{k}={v}" for k, v in sorted(changes.items()))
            if isinstance(value, ModelReport):
                return (
                    f"{listed} needs a new G: {value.id} fitted, nothing changed yet. Check it "
                    f"in tab *Model* and press *Accept G* to run it with {listed}"
                )
            return f"hyperparameters applied: {listed}"

        return self._do(
            "hyperparameter change", lambda: self.backend.set_hyper(dict(changes)), done
        )

    def set_controller(self, name: str) -> ActionResult:
        """Selects the controller (confirmed by the planner)."""
        return self._do(
            "controller change",
            lambda: self.backend.set_controller(name),
            lambda _: f"controller {name} running",
        )

    def start_walk(self, step_length: float, step_duration: float) -> ActionResult:
        """Starts walking at ``step_length`` [m] per ``step_duration`` [s]; succeeds only
        once the device reports walking."""
        return self._do(
            "walk",
            lambda: self.backend.start_walk(step_length, step_duration),
            lambda _: (
                f"walking: step {step_length:.3f} m every {step_duration:.2f} s "
                f"({step_length / step_duration:.3f} m/s)"
            ),
        )

    # --- immediate actions: never wait for the long ones ----------------------------------
    def stop_walk(self) -> ActionResult:
        """Stops at the end of the current step (cancels a start or a collection)."""
        return self._run("stop", self.backend.stop_walk, lambda _: "stop requested")

    def push(self, force_n: float, duration_s: float) -> ActionResult:
        """Pushes the torso along -x (refused unless walking or standing)."""
        return self._run(
            "push",
            lambda: self.backend.push(force_n, duration_s),
            lambda _: f"push {force_n:.0f} N for {duration_s:.2f} s",
        )

    def estop(self) -> ActionResult:
        """Emergency stop, latched until reset; cancels what is under way."""
        return self._run(
            "e-stop",
            self.backend.estop,
            lambda _: "E-STOP latched: the device stops to a stand. Press *Reset faults* to go on",
        )

    def reset_faults(self) -> ActionResult:
        """Clears latched faults."""
        return self._run("reset", self.backend.reset_faults, lambda _: "faults reset")


def describe_model(m: ModelReport) -> str:
    """One line with the figures the operator judges a G by."""
    pe = "persistently exciting" if m.exciting else "NOT persistently exciting"
    return (
        f"{m.id} from {len(m.datasets)} dataset(s), rank {m.rank}/{m.rank_required} ({pe}), "
        f"cond {m.cond:.3g}, held-out RMSE {m.heldout_rmse * 1000:.2f} mm, "
        f"{m.predictor} non-causality {m.noncausality:.3f} "
        f"(T={m.T}, T_ini={m.T_ini}, N={m.N}, dt={m.dt:g} s, payload {m.payload_kg:.0f} kg)"
    )
