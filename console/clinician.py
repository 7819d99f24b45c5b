"""The clinician's page: a second, simpler web page for the person beside the user.

Its own Viser server (its own URL, by default the engineer's port + 1) on the same
:class:`~console.session.ConsoleSession` as the engineer's page, so both can be open at once
and act on the same device: E-STOP (never waits), start and stop walking with the step
length, the session summary and notes. *Reset faults* is there too, with the advice the
engineer's page gives, or an E-STOP would leave this page stuck. Nothing else: no tuning,
no data, no model, no 3D scene.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import viser

from console.session import ConsoleSession, fault_advice
from console.ui_common import MessageBox, on_click, set_md
from console.ui_session import NotesBox, summary_md
from core.errors import ConfigError


@dataclass(frozen=True)
class ClinicianConfig:
    """Where the clinician's page is served."""

    host: str = "127.0.0.1"
    """Interface to bind (loopback unless the operator asks otherwise)."""
    port: int = 8081
    """Requested port; a busy one moves to the next free one."""
    refresh_hz: float = 2.0
    """Summary and status refresh rate [Hz]."""
    step_duration: float = 1.0
    """Step duration the walk is started with [s] (the device's own)."""

    def __post_init__(self) -> None:
        if not 0.2 <= self.refresh_hz <= 10.0:
            raise ConfigError(f"refresh_hz must lie in [0.2, 10] Hz, got {self.refresh_hz}")


def status_line(session: ConsoleSession) -> str:
    """Mode and step in words, or what to do about a latched fault."""
    st = session.backend.latest_state()
    if st is None:
        return "_waiting for the device..._"
    if st.faults:
        return fault_advice(st.faults, st.mode)
    return f"The device is **{st.mode}** (step {st.step_index})."


class ClinicianApp:
    """The clinician's page and its refresh thread."""

    def __init__(self, session: ConsoleSession, config: ClinicianConfig | None = None) -> None:
        self.config = cfg = config or ClinicianConfig()
        self.session = session
        self.server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
        self.server.gui.configure_theme(control_width="large", dark_mode=False,
                                        show_logo=False)  # fmt: skip
        self.server.scene.set_up_direction("+z")
        self._build()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="clinician-page", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """Address of the page."""
        return f"http://{self.config.host}:{self.server.get_port()}"

    def _build(self) -> None:
        gui, s = self.server.gui, self.session
        gui.add_markdown("## exo-ddpc · session")
        self.estop = gui.add_button("E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON)
        self.status = gui.add_markdown(status_line(s))
        self.reset = gui.add_button("Reset faults", icon=viser.Icon.RESTORE)
        self.msg = MessageBox(gui)
        self.step_length = gui.add_number("Step length [m]", 0.12, min=0.05, max=0.2, step=0.01)
        self.start = gui.add_button("Start walking", color="green", icon=viser.Icon.WALK)
        self.stop = gui.add_button("Stop walking", icon=viser.Icon.PLAYER_STOP)
        on_click(self.estop, lambda c: self.msg.show(s.estop(), c, s.fault_edges))
        on_click(self.reset, lambda c: self.msg.show(s.reset_faults(), c, s.fault_edges))
        on_click(self.start, self._start)
        on_click(self.stop, lambda c: self.msg.show(s.stop_walk(), c, s.fault_edges))
        gui.add_markdown("### This session")
        self.summary = gui.add_markdown(summary_md(None, short=True))
        with gui.add_folder("Notes and bookmarks"):  # its own box, as in the Session tab
            self.notes = NotesBox(gui, s)

    def _start(self, client: Any) -> None:
        s = self.session
        result = s.start_walk(float(self.step_length.value), self.config.step_duration)
        self.msg.show(result, client, s.fault_edges)

    def _loop(self) -> None:
        period = 1.0 / self.config.refresh_hz
        while not self._stop.wait(period):
            try:
                self.refresh()
            except Exception as exc:  # keep the page alive, but say what broke
                set_md(self.status, f"**page refresh failed**: {type(exc).__name__}: {exc}")

    def refresh(self) -> None:
        """Status, summary and notes (only while someone watches)."""
        if not self.server.get_clients():
            return
        s = self.session
        set_md(self.status, status_line(s))
        summary = s.recorder.summary() if s.recorder is not None else None
        set_md(self.summary, summary_md(summary, short=True))
        self.notes.refresh(summary)
        self.msg.expire(s.fault_edges)
        self.notes.msg.expire(s.fault_edges)

    def close(self) -> None:
        """Stops the refresh thread and the server."""
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.server.stop()
