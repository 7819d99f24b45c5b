"""The console's link to the device and the planner over the bridge: the stream buffers,
commands that confirm their effect, and planner configurations confirmed by the planner.

Nothing here waits on the console's action lock. :meth:`DeviceLink.estop` and
:meth:`DeviceLink.stop` go straight to :class:`bridge.client.BridgeClient` from any thread and
bump :attr:`DeviceLink.epoch`; a start or a configuration under way sees the change and gives
up instead of (re)starting a walk. :meth:`DeviceLink.start` succeeds only once the device
reports walking; :meth:`DeviceLink.configure` only once the planner's own status reports the
requested configuration in force (or says why it failed).
"""

from __future__ import annotations

import random
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from bridge.client import BridgeClient
from bridge.staleness import BLOCKING_FAULTS
from console.backend import PlannerInForce
from console.session import fault_names
from core.errors import ConfigError, FaultError
from core.types import ExoState, PlanSegment

STANDING = ("idle", "standing")
"""Modes in which the device stands still."""


def in_force_of(status: Any) -> PlannerInForce | None:
    """The planner's configuration report inside its status message (None if absent)."""
    cfg = getattr(status, "config", None)
    if cfg is None:
        return None
    return PlannerInForce(cfg.seq, cfg.state, cfg.controller, cfg.model_id, cfg.digest, cfg.error)


class DeviceLink:
    """Buffers, commands and planner settings over one client (the caller owns the client).

    Args:
        client: The bridge client.
        ack_timeout: Wait for a command's acknowledgement [s].
        estop_timeout: Wait for the E-STOP's acknowledgement [s].
        start_timeout: Wait for the device to report walking after its start ack [s].
        history: States (and plans / 4) kept between two drains [-].
    """

    def __init__(
        self,
        client: BridgeClient,
        ack_timeout: float = 5.0,
        estop_timeout: float = 1.0,
        start_timeout: float = 10.0,
        history: int = 20000,
    ) -> None:
        self.client = client
        self.ack_timeout = ack_timeout
        self.estop_timeout = estop_timeout
        self.start_timeout = start_timeout
        self._lock = threading.Lock()  # buffers, epoch, counters: held for microseconds only
        self._states: deque[ExoState] = deque(maxlen=history)
        self._plans: deque[PlanSegment] = deque(maxlen=max(1, history // 4))
        self._qp_max = 0.0
        self._epoch = 0
        self._config_seq = random.getrandbits(24) << 8  # unique among this planner's senders
        self.tap: Callable[[list[ExoState]], None] | None = None
        """Called with every batch of received states (collection recording)."""
        self._stop = threading.Event()
        self._pump = threading.Thread(target=self._run_pump, name="stack-pump", daemon=True)
        self._pump.start()

    # --- streams -------------------------------------------------------------------------
    def _run_pump(self) -> None:
        while not self._stop.wait(0.01):
            self.pump()

    def pump(self) -> None:
        """Moves what the client received into the console's buffers (the pump thread)."""
        states = self.client.drain_states()
        plans = self.client.drain_plans()
        tap = self.tap
        if tap is not None and states:
            tap(states)
        with self._lock:
            self._states.extend(states)
            self._plans.extend(p.segment for p in plans)
            for p in plans:
                if p.solve_ms > self._qp_max:
                    self._qp_max = p.solve_ms

    def drain_states(self) -> list[ExoState]:
        """Every state since the previous call, oldest first."""
        with self._lock:
            out = list(self._states)
            self._states.clear()
        return out

    def drain_plans(self) -> list[PlanSegment]:
        """Every plan since the previous call, oldest first."""
        with self._lock:
            out = list(self._plans)
            self._plans.clear()
        return out

    @property
    def qp_max_ms(self) -> float:
        """Largest solve time of the plans received since start or :meth:`reset_qp_max` [ms]."""
        return self._qp_max

    def reset_qp_max(self) -> None:
        """Starts :attr:`qp_max_ms` over."""
        with self._lock:
            self._qp_max = 0.0

    def mode(self) -> str:
        """The device's mode as last reported ("idle" before the first state)."""
        st = self.client.latest_state()
        return st.mode if st is not None else "idle"

    # --- stop and e-stop (any thread, never wait on anything but the device's ack) --------
    @property
    def epoch(self) -> int:
        """Stops and e-stops so far [-]."""
        return self._epoch

    def _bump(self) -> None:
        with self._lock:
            self._epoch += 1

    def estop(self) -> str:
        """Sends the E-STOP on the device's lane (:meth:`bridge.client.BridgeClient.estop`:
        its own key at REAL_TIME priority, behind no queue and no lock of another command);
        returns the device's answer (FaultError when none)."""
        self._bump()
        res = self.client.estop(timeout=self.estop_timeout)
        if not res.acked:
            raise FaultError(
                f"the device did not acknowledge the E-STOP within {self.estop_timeout:g} s "
                "(it stays queued there): use the device's own emergency stop"
            )
        if not res.ok:
            raise FaultError(f"the device refused the E-STOP: {res.message}")
        return res.message

    def stop(self) -> str:
        """Sends stop on the device's lane (to a stand at the end of the step; disarms a
        pending start)."""
        self._bump()
        return self.command("stop")

    # --- commands ------------------------------------------------------------------------
    def send(self, kind: str, timeout: float | None = None, **kw: Any) -> tuple[bool, str]:
        """One device command: (executed, the device's answer or why there was none)."""
        res = self.client.send(kind, **kw, timeout=timeout or self.ack_timeout)
        return res.ok, res.message

    def command(self, kind: str, timeout: float | None = None, **kw: Any) -> str:
        """One device command; FaultError with the device's reason when it is refused."""
        ok, msg = self.send(kind, timeout, **kw)
        if not ok:
            raise FaultError(f"the device refused {kind}: {msg}")
        return msg

    def check_epoch(self, epoch: int, what: str) -> None:
        """FaultError if a stop or E-STOP came since ``epoch`` (``what`` is given up)."""
        if self._epoch != epoch:
            raise FaultError(f"stop or E-STOP pressed meanwhile: {what} given up")

    def start(self, epoch: int) -> str:
        """Starts the walk; returns once the device reports walking.

        Args:
            epoch: :attr:`epoch` when the operator pressed start (a stop since cancels it).

        Raises:
            FaultError: Saying why the device does not walk (it is disarmed again, so it
                will not start later by itself).
        """
        st = self.client.latest_state()
        if st is None:
            raise FaultError("no state from the device yet: wait until the status shows it")
        if st.faults & BLOCKING_FAULTS:
            names = ", ".join(fault_names(st.faults & BLOCKING_FAULTS))
            raise FaultError(f"{names} latched: press *Reset faults* first")
        self.check_epoch(epoch, "the start")
        before = self._device_counters()
        ack = self.command("start")
        end = time.monotonic() + self.start_timeout
        while True:
            st = self.client.latest_state()
            if st is not None and st.mode == "walking":
                return ack
            if self._epoch != epoch:
                raise FaultError("stop or E-STOP pressed while starting: the device was stopped")
            if st is not None and st.faults & BLOCKING_FAULTS:
                self.send("stop")
                names = ", ".join(fault_names(st.faults & BLOCKING_FAULTS))
                raise FaultError(f"{names} latched while starting: press *Reset faults* first")
            if time.monotonic() > end:
                self.send("stop")  # disarm: it must not walk off later on its own
                raise FaultError(self._why_not_walking(ack, before))
            time.sleep(0.005)

    def _device_counters(self) -> dict[str, int]:
        st = self.client.status("device")
        return dict(st.counters) if st is not None else {}

    def _why_not_walking(self, ack: str, before: Mapping[str, int]) -> str:
        now = self._device_counters()
        rejected = {
            k.removeprefix("plan_rejected_"): now[k] - before.get(k, 0)
            for k in now
            if k.startswith("plan_rejected_") and now[k] > before.get(k, 0)
        }
        accepted = now.get("plan_accepted", 0) - before.get("plan_accepted", 0)
        parts = [
            f"the device answered '{ack}' but did not walk within {self.start_timeout:g} s",
            f"{accepted} plans accepted meanwhile",
        ]
        if rejected:
            parts.append(
                "plans rejected: " + ", ".join(f"{n} {r}" for r, n in sorted(rejected.items()))
            )
        pst = self.client.status("planner")
        if pst is not None:
            failed = pst.counters.get("solve_failed", 0)
            err = pst.info.get("solve_error", "")
            parts.append(f"planner {pst.info.get('controller', '?')}: {failed} failed solves")
            if err:
                parts.append(f"last solve error: {err}")
        if not self.client.peer("planner").alive:
            parts.append("the planner's heartbeat is missing")
        return "; ".join(parts) + ". It was disarmed; fix the cause and press *Start walking* again"

    # --- planner configuration -----------------------------------------------------------
    def in_force(self) -> PlannerInForce | None:
        """What the planner last reported running."""
        return in_force_of(self.client.status("planner"))

    def configure(
        self, expect: tuple[str, str, str], timeout: float, **args: Any
    ) -> PlannerInForce:
        """Sends one ``apply`` setting and waits until the planner reports it in force.

        Args:
            expect: (controller, model id, hyperparameters digest) it must then report.
            timeout: Wait for the planner's report [s] (a DDPC build takes seconds).
            **args: The setting (see bridge.planner_host.parse_apply).

        Raises:
            ConfigError: The planner refused it or its build failed (the previous planner
                runs on).
            FaultError: No acknowledgement, no report in time, or a different one.
        """
        with self._lock:
            self._config_seq += 1
            seq = self._config_seq
        res = self.client.configure_planner("apply", timeout=self.ack_timeout, seq=seq, **args)
        if not res.acked:
            raise FaultError(f"the planner did not answer: {res.message}")
        if not res.ok:
            raise ConfigError(res.message)
        end = time.monotonic() + timeout
        while True:
            got = self.in_force()
            if got is not None and got.seq == seq and got.state != "building":
                break
            if time.monotonic() > end:
                state = "no report" if got is None else f"{got.state} (configuration {got.seq})"
                raise FaultError(
                    f"the planner did not report configuration {seq} within {timeout:g} s "
                    f"(it reports {state}); see the planner log"
                )
            time.sleep(0.02)
        if got.state == "failed":
            raise ConfigError(
                f"the planner could not build it: {got.error} (it runs on with "
                f"{got.controller}{' and G ' + got.model_id if got.model_id else ''})"
            )
        if (got.controller, got.model_id, got.digest) != expect:
            raise FaultError(
                f"the planner reports {got.controller}, G '{got.model_id}', hyperparameters "
                f"{got.digest} in force, not the requested {expect[0]}, G '{expect[1]}', "
                f"{expect[2]}"
            )
        return got

    def close(self) -> None:
        """Stops the pump thread."""
        self._stop.set()
        if self._pump.is_alive():
            self._pump.join(timeout=1.0)
