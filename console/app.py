"""The Viser web console: layout of the page and its refresh loop.

One :class:`ConsoleApp` serves every browser tab from the same server state (scene and GUI
are broadcast), so several tabs see the same device; all actions go through the
:class:`~console.session.ConsoleSession` and its lock.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass

import viser

from console.session import ConsoleSession
from console.ui_common import on_click, report, set_md
from console.ui_control import HyperPanel, WalkPanel, status_md
from console.ui_plots import LivePlots
from console.ui_setup import DataPanel, ModelPanel, ProfilePanel
from console.view3d import DeviceView
from core.errors import ConfigError


@dataclass(frozen=True)
class ConsoleConfig:
    """How the web console is served and refreshed."""

    host: str = "127.0.0.1"
    """Interface to bind (loopback unless the operator asks otherwise)."""
    port: int = 8080
    """Requested port; a busy one moves to the next free one (see ConsoleApp.port)."""
    view_hz: float = 25.0
    """3D view refresh rate [Hz] (>= 20)."""
    panel_hz: float = 5.0
    """Status, plots and lists refresh rate [Hz]."""

    def __post_init__(self) -> None:
        if not 20.0 <= self.view_hz <= 120.0:
            raise ConfigError(f"view_hz must lie in [20, 120] Hz, got {self.view_hz}")
        if not 0.5 <= self.panel_hz <= self.view_hz:
            raise ConfigError(f"panel_hz must lie in [0.5, view_hz], got {self.panel_hz}")


def guide_md(session: ConsoleSession) -> str:
    """The next step of collect -> rebuild G -> accept -> DDPC walk, for the operator."""
    be = session.backend
    st = be.latest_state()
    if st is not None and st.faults:
        return "**Faults are latched.** Bring the device to a stand, then press *Reset faults*."
    if not be.datasets():
        return (
            "Step 1/4: the **nominal** controller walks without data (tab *Walk*). For DDPC, "
            "open tab *Data* and press *Run data collection*."
        )
    models = be.models()
    if not models:
        return "Step 2/4: open tab *Model* and press *Rebuild G*."
    if not any(m.active for m in models):
        return "Step 3/4: check rank, conditioning and error in tab *Model*, then *Accept G*."
    if be.planner_status().controller != "ddpc":
        return "Step 4/4: in tab *Tuning* pick controller **ddpc**, then *Start walking*."
    return "DDPC is active with G **" + be.planner_status().model_id + "**."


class ConsoleApp:
    """The web page on a Viser server plus the thread that keeps it current."""

    def __init__(self, session: ConsoleSession, config: ConsoleConfig | None = None) -> None:
        self.config = config or ConsoleConfig()
        self.session = session
        self.server = viser.ViserServer(host=self.config.host, port=self.config.port)
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self._build()
        self._stop = threading.Event()
        self.frames = 0
        """3D view updates so far (the refresh rate is frames / uptime)."""
        self._thread = threading.Thread(target=self._loop, name="console-refresh", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port actually bound."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        """Address of the page."""
        return f"http://{self.config.host}:{self.port}"

    def _build(self) -> None:
        gui, s = self.server.gui, self.session
        gui.add_markdown("## exo-ddpc console")
        self.estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON)
        self.reset = gui.add_button("Reset faults", icon=viser.Icon.RESTORE)
        self.top_msg = gui.add_markdown("")
        on_click(self.estop, lambda c: report(self.top_msg, s.estop(), c))
        on_click(self.reset, lambda c: report(self.top_msg, s.reset_faults(), c))
        tabs = gui.add_tab_group()
        with tabs.add_tab("Walk", viser.Icon.WALK):
            self.walk = WalkPanel(gui, s)
        with tabs.add_tab("Profile", viser.Icon.USER):
            self.profile = ProfilePanel(gui, s)
        with tabs.add_tab("Data", viser.Icon.DATABASE):
            self.data = DataPanel(gui, s)
        with tabs.add_tab("Model", viser.Icon.MATH_FUNCTION):
            self.model = ModelPanel(gui, s)
        with tabs.add_tab("Tuning", viser.Icon.ADJUSTMENTS):
            self.hyper = HyperPanel(gui, s)
        # Below the tabs: their text changes several times a second and must not move them.
        self.guide = gui.add_markdown(guide_md(s))
        self.status = gui.add_markdown("_waiting for the device..._")
        self.follow = gui.add_checkbox("Camera follows the device", True)
        with gui.add_folder("Live plots"):
            self.plots = LivePlots(gui)
        self.view = DeviceView(self.server, s.backend.mjcf_path())

    def _loop(self) -> None:
        period = 1.0 / self.config.view_hz
        every = max(1, round(self.config.view_hz / self.config.panel_hz))
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self._refresh(panels=self.frames % every == 0)
            except Exception as exc:  # keep the page alive, but say what broke
                msg = f"console refresh failed: {type(exc).__name__}: {exc}"
                print(msg, file=sys.stderr)
                self.session.log.append(msg)
                self.status.content = f"**{msg}**"
                time.sleep(1.0)
            self.frames += 1
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -1.0:
                next_t = time.perf_counter()
            self._stop.wait(max(0.0, delay))

    def _refresh(self, panels: bool) -> None:
        snap = self.session.poll()
        if snap.state is not None:
            self.view.update(snap.state, snap.plan)
        self.plots.add(snap.states)
        if not panels:
            return
        be = self.session.backend
        rec = self.session.recorder
        metrics = rec.metrics() if rec is not None else None
        if self.follow.value and snap.state is not None:
            for client in self.server.get_clients().values():
                self.view.follow(client, snap.state)
        set_md(self.status, status_md(snap.state, be.planner_status(), metrics))
        set_md(self.guide, guide_md(self.session))
        self.plots.flush()
        self.data.refresh()
        self.model.refresh()
        self.hyper.sync(keep_fields=True)

    def close(self) -> None:
        """Stops the refresh loop and the web server."""
        self._stop.set()
        self._thread.join(timeout=3.0)
        self.server.stop()
