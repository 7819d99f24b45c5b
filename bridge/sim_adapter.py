"""Adapter from :class:`sim.exoskeleton.SimulatedExoskeleton` to the device node's backend
interface, recording the same walking metrics as ``sim.walk_session`` while it walks.

This module only wires the simulator in (it computes nothing of its own beyond feeding the
simulator's :class:`sim.metrics.MetricsRecorder` exactly as ``walk_session`` does).
"""

from __future__ import annotations

import time
from typing import Any

from core.errors import ConfigError
from core.types import LEFT, ExoState, PlanSegment
from sim.exoskeleton import ExoConfig, SimulatedExoskeleton
from sim.gait import SINGLE
from sim.metrics import MetricsRecorder, WalkMetrics
from sim.plant_names import DEFAULT_PLANT
from sim.profile import list_profiles, load_profile, with_operator_payload

WALKING = ("walking", "stopping", "estop")


class SimBackend:
    """The simulated exoskeleton as an :class:`bridge.exo_node.ExoBackend`.

    Args:
        exo: The simulated exoskeleton (idle, standing).
    """

    def __init__(self, exo: SimulatedExoskeleton) -> None:
        self.exo = exo
        self.dt = exo.dt
        self.recorder = MetricsRecorder(exo.dt)
        self._recording = False
        self._n_touch = len(exo.touchdowns)
        self._wall0 = time.perf_counter()

    def tick(self) -> ExoState:
        """One 1 ms tick; feeds the metrics from the first start on."""
        st = self.exo.tick()
        if self._recording:
            self._record(st)
        return st

    def _record(self, st: ExoState) -> None:
        ctl, rec = self.exo.ctl, self.recorder
        mu = self.exo.judged.mu  # the true CoP where the controller reads estimates
        cop = mu[0:2] if st.stance == LEFT else mu[2:4]
        rec.tick(
            st.mode in WALKING, ctl.segment.kind == SINGLE, cop, ctl.y_act, ctl.targets.y, st.tau,
            st.stance, self.exo.plant.drive_cut_view,
        )
        while self._n_touch < len(self.exo.touchdowns):
            rec.touchdown(*self.exo.touchdowns[self._n_touch])
            self._n_touch += 1
        if st.mode == "fallen":
            rec.fall()

    def submit_plan(self, plan: PlanSegment) -> None:
        """Hands an accepted plan to the low-level controller."""
        self.exo.submit_plan(plan)

    def profiles(self) -> list[str]:
        """The shipped profiles (``sim/profiles/*.toml``): the only ones the wire may load."""
        return list_profiles()

    def command(self, kind: str, **kwargs: Any) -> None:
        """Forwards a command; the first start begins the metrics. ``profile`` loads a shipped
        profile by name only (``payload`` [kg] added on the pelvis), never a path."""
        if kind == "profile":
            name = str(kwargs["name"])
            if name not in list_profiles():
                raise ConfigError(f"unknown profile {name!r}; pick one of {list_profiles()}")
            profile = with_operator_payload(load_profile(name), float(kwargs.get("payload", 0)))
            kwargs = {"name": profile}
        self.exo.command(kind, **kwargs)
        if kind == "start" and not self._recording and self.exo.mode == "walking":
            self._recording = True
            self._n_touch = len(self.exo.touchdowns)
            self._wall0 = time.perf_counter()

    def metrics(self) -> WalkMetrics:
        """Walking metrics since the first start (as ``ddpc walk`` reports them)."""
        return self.recorder.result(time.perf_counter() - self._wall0)


def make_sim_backend(profile: str | None = None, step_length: float | None = None,
                     plant: str = DEFAULT_PLANT) -> SimBackend:
    """A SimBackend on a fresh simulated exoskeleton.

    Args:
        profile: Profile name or TOML path (default profile when None).
        step_length: Step length [m] (the simulator's default when None).
        plant: "realistic" or "ideal" (:mod:`sim.plant_presets`).
    """
    from sim.plant_presets import plant_options

    cfg = ExoConfig() if step_length is None else ExoConfig(step_length=step_length)
    return SimBackend(SimulatedExoskeleton(profile or "default", config=cfg,
                                           plant_options=plant_options(plant)))
