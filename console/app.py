"""The Viser web console: layout of the page and its refresh loop.

One :class:`ConsoleApp` serves every browser tab from the same server state (scene and GUI
are broadcast), so several tabs see the same device. Long actions go through the
:class:`~console.session.ConsoleSession` and its lock; E-STOP, stop, push and reset never wait
for them. Messages describe the device as it is: latched faults are named with what to
press, and an action's message clears once it is stale.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import viser

from console import viser_events
from console.session import ConsoleSession, fault_advice
from console.ui_common import MessageBox, on_click, set_md
from console.ui_control import HyperPanel, WalkPanel, status_md
from console.ui_plots import LivePlots
from console.ui_session import SessionPanel
from console.ui_setup import DataPanel, ModelPanel, ProfilePanel
from console.view3d import DeviceView
from core.errors import ConfigError

LISTS_EVERY_S = 2.0
"""Refresh period of the dataset and G lists (they read the data folder) [s]."""


@dataclass(frozen=True)
class ConsoleConfig:
    """How the web console is served and refreshed."""

    host: str = "127.0.0.1"
    """Interface to bind (loopback unless the operator asks otherwise)."""
    port: int = 8080
    """Requested port; a busy port moves to the next free one (see ConsoleApp.port)."""
    view_hz: float = 25.0
    """3D view refresh rate [Hz] (>= 20)."""
    panel_hz: float = 5.0
    """Status, plots and lists refresh rate [Hz]."""
    data_dir: Path | None = None
    """Data folder of the Session tab's presets and histories (None: no Session tab)."""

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
        return "**Faults are latched**: see the message under *Reset faults*."
    progress = be.collect_progress()
    if progress.running:
        return (
            f"Collecting data ({progress.message}): the device walks by itself. Wait for the "
            "collection to finish (tab *Data*); *Stop walking* or *E-STOP* cancels it."
        )
    if not be.datasets():
        return (
            "Step 1/4: the **nominal** controller walks without data (tab *Walk*). For DDPC, "
            "open tab *Data* and press *Run data collection*."
        )
    cand = be.candidate()
    if cand is not None:
        return (
            f"Step 3/4: G **{cand.id}** is fitted but not running: check its rank, "
            "conditioning and error in tab *Model*, then press *Accept G*."
        )
    models = be.models()
    if not models:
        return "Step 2/4: open tab *Model* and press *Rebuild G*."
    if not any(m.active for m in models):
        return "Step 3/4: in tab *Model* press *Rebuild G*, check it, then *Accept G*."
    ps = be.planner_status()
    if ps.controller != "ddpc":
        return "Step 4/4: in tab *Tuning* pick controller **ddpc**, then *Start walking*."
    return f"DDPC is active with G **{ps.model_id}** (the planner's report)."


class ConsoleApp:
    """The web page on a Viser server plus the thread that keeps it current."""

    def __init__(self, session: ConsoleSession, config: ConsoleConfig | None = None) -> None:
        self.config = config or ConsoleConfig()
        self.session = session
        viser_events.install()  # page updates from our threads (see console.viser_events)
        self.server = viser.ViserServer(host=self.config.host, port=self.config.port)
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self._build()
        self._stop = threading.Event()
        self.frames = 0
        """3D view updates so far (the refresh rate is frames / uptime)."""
        self.errors = 0
        """Refresh passes that failed (each is printed and shown) [-]."""
        self._lists_at = 0.0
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
        self.faults_md = gui.add_markdown("")
        self.top_msg = MessageBox(gui)
        on_click(self.estop, lambda c: self.top_msg.show(s.estop(), c, s.fault_edges))
        on_click(self.reset, lambda c: self.top_msg.show(s.reset_faults(), c, s.fault_edges))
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
        self.session_tab: SessionPanel | None = None
        if self.config.data_dir is not None:
            with tabs.add_tab("Session", viser.Icon.NOTEBOOK):
                self.session_tab = SessionPanel(gui, s, self.config.data_dir)
        # Below the tabs: their text changes several times a second and must not move them.
        self.guide = gui.add_markdown(guide_md(s))
        self.status = gui.add_markdown("_waiting for the device..._")
        self.reset_qp = gui.add_button("Reset QP max", icon=viser.Icon.RESTORE)
        on_click(self.reset_qp, lambda _: s.backend.reset_qp_max())
        self.follow = gui.add_checkbox("Camera follows the device", True)
        with gui.add_folder("Live plots"):
            self.plots = LivePlots(gui)
        self.view = DeviceView(self.server, s.backend.mjcf_path())
        self.messages = (self.top_msg, self.walk.msg, self.profile.msg, self.data.msg,
                         self.model.msg, self.hyper.msg)  # fmt: skip

    def _loop(self) -> None:
        period = 1.0 / self.config.view_hz
        every = max(1, round(self.config.view_hz / self.config.panel_hz))
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self._refresh(panels=self.frames % every == 0)
            except Exception as exc:  # keep the page alive, but say what broke
                self.errors += 1
                msg = f"console refresh failed: {type(exc).__name__}: {exc}"
                print(msg, file=sys.stderr)
                traceback.print_exc(file=sys.stderr)
                self.session.log.append(msg)
                self.status.content = f"**{msg}**"
                self._stop.wait(1.0)
            self.frames += 1
            next_t += period
            delay = next_t - time.perf_counter()
            if delay < -1.0:
                next_t = time.perf_counter()
            self._stop.wait(max(0.0, delay))

    def _refresh(self, panels: bool) -> None:
        snap = self.session.poll()
        self.plots.add(snap.states, snap.plans)
        watched = bool(self.server.get_clients())
        if snap.state is not None and watched:  # nobody watching: the scene can wait
            self.view.update(snap.state, snap.plan)
        if not panels:
            return
        s, be = self.session, self.session.backend
        rec = s.recorder
        metrics = rec.metrics() if rec is not None else None
        st = snap.state
        if self.follow.value and st is not None and self.view.shown:
            for client in self.server.get_clients().values():
                self.view.follow(client, st)
        set_md(self.faults_md, fault_advice(st.faults, st.mode) if st is not None else "")
        set_md(self.status, status_md(st, be.planner_status(), metrics, s.busy))
        set_md(self.guide, guide_md(s))
        for box in self.messages:
            box.expire(s.fault_edges)
        if watched:
            self.plots.flush()
        now = time.monotonic()
        if now - self._lists_at > LISTS_EVERY_S or s.busy or be.collect_progress().running:
            self._lists_at = now
            self.data.refresh()
            self.model.refresh()
        self.hyper.sync(keep_fields=True)
        if self.session_tab is not None and watched:
            self.session_tab.refresh()

    def close(self) -> None:
        """Stops the refresh loop and the web server; hands the last states to the recorder."""
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.server.stop()
        self.session.flush_recording()
