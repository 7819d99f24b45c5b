"""Collection walks driven over the bridge: command the device, record what it reports.

One episode per step length: set the step length, start, walk ``episode_s`` of device time,
stop, wait for the stand. The device's own state stream (as the console receives it) is
recorded in the ``sim.collect`` episode format, so ``ddpc fit`` and the console read the
same files. The state publisher may drop states under load: short gaps (up to
:data:`MAX_GAP_TICKS`, at most :data:`MAX_FILLED_FRACTION` of the episode) are filled by linear
interpolation and counted in the episode's metadata (``gaps``, ``ticks_interpolated``,
``max_gap_ticks``); more fails the episode.
Runs in its own thread; progress is a :class:`CollectProgress`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

from console.backend import CollectProgress
from console.stack_data import DataStore
from core.errors import DdpcError, FaultError
from core.types import ExoState
from sim.collect import COLLECTION_KIND, FIELDS
from sim.dataset import DatasetMeta, TickRecorder

MAX_GAP_TICKS = 100
"""Longest run of lost states that is interpolated [ticks]. A busy console process (the
bridge decodes every state in Python) loses up to ~70 ms of states on a loaded 2-core
machine; the CoM is smooth over that, the CoP is not across a stance switch, hence also the
:data:`MAX_FILLED_FRACTION` bound and the counts in the metadata."""
MAX_FILLED_FRACTION = 0.10
"""Largest share of an episode's ticks that may be interpolated [-]."""

Send = Callable[..., tuple[bool, str]]
"""send(kind, value=..) -> (ok, message): a device command through the bridge."""


class CollectionRun:
    """The background collection of one button press.

    Args:
        send: Sends a device command and returns (ok, message).
        store: Where episodes are written.
        lengths: Step length of each episode [m].
        episode_s: Walking time of each episode (device time) [s].
        meta: Builds an episode's metadata from its step length.
        wall_timeout: Wall-clock limit per episode [s].
    """

    def __init__(
        self,
        send: Send,
        store: DataStore,
        lengths: Sequence[float],
        episode_s: float,
        meta: Callable[[float], DatasetMeta],
        wall_timeout: float = 300.0,
    ) -> None:
        self._send, self._store, self._meta = send, store, meta
        self._lengths = [float(x) for x in lengths]
        self._collection = store.new_collection()
        self._episode_s = episode_s
        self._wall_timeout = wall_timeout
        self._lock = threading.Lock()
        self._rec: TickRecorder | None = None
        self._step0 = 0
        self._seq = -1
        self._prev: ExoState | None = None
        self.gaps = 0
        """Gaps in the state stream during the current episode [-]."""
        self.filled = 0
        """Ticks interpolated over those gaps [-]."""
        self.max_gap = 0
        """Longest gap [ticks]."""
        self._last: ExoState | None = None
        self.progress = CollectProgress(True, 0, len(self._lengths), "starting...")
        self._cancel = threading.Event()
        self.saved: list[str] = []
        self._thread = threading.Thread(target=self._run, name="collect", daemon=True)
        self._thread.start()

    def tap(self, states: list[ExoState]) -> None:
        """Feeds states as the backend receives them (any thread)."""
        with self._lock:
            if states:
                self._last = states[-1]
            rec = self._rec
            if rec is None:
                if states:
                    self._seq, self._prev = states[-1].seq, states[-1]
                return
            for s in states:
                missing = s.seq - self._seq - 1 if self._seq >= 0 and self._prev else 0
                if missing > 0:
                    self._fill(self._prev, s, missing)
                self._seq, self._prev = s.seq, s
                self._append(s)

    def _append(self, s: ExoState, t=None, mu=None, eta=None) -> None:
        self._rec.append(
            t=s.t if t is None else t, stance=s.stance, phase=s.phase,
            step_index=s.step_index - self._step0, walking=float(s.mode == "walking"),
            mu=s.mu if mu is None else mu, eta=s.eta if eta is None else eta,
        )  # fmt: skip

    def _fill(self, a: ExoState, b: ExoState, missing: int) -> None:
        """Ticks lost on the way (the state publisher drops under load): interpolated
        linearly when short, else the episode is refused."""
        self.gaps += 1
        self.filled += missing
        self.max_gap = max(self.max_gap, missing)
        if missing > MAX_GAP_TICKS:
            return  # refused at the end of the episode
        for j in range(1, missing + 1):
            w = j / (missing + 1)
            self._append(a, t=(1 - w) * a.t + w * b.t, mu=(1 - w) * a.mu + w * b.mu,
                         eta=(1 - w) * a.eta + w * b.eta)  # fmt: skip

    def cancel(self) -> None:
        """Stops after the current episode's stop command (e-stop, shutdown)."""
        self._cancel.set()

    @property
    def running(self) -> bool:
        """Whether the thread is still working."""
        return self._thread.is_alive()

    def _wait(
        self,
        cond: Callable[[ExoState], bool],
        what: str,
        timeout: float,
        on_state: Callable[[ExoState], None] | None = None,
    ) -> ExoState:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self._check_cancel(what)
            st = self._last
            if st is not None and st.mode == "fallen":
                raise FaultError("the device fell during collection; reset and retry shorter steps")
            if st is not None and cond(st):
                return st
            if st is not None and on_state is not None:
                on_state(st)
            time.sleep(0.01)
        raise FaultError(f"collection timed out waiting for {what}")

    def _check_cancel(self, what: str) -> None:
        if self._cancel.is_set():
            raise FaultError(f"collection cancelled (stop or E-STOP) while waiting for {what}")

    def _command(self, kind: str, **kw: float) -> None:
        ok, msg = self._send(kind, **kw)
        if not ok:
            raise FaultError(f"the device refused {kind}: {msg}")

    def _start(self) -> None:
        """Starts one walk, unless a stop or E-STOP came (then, or if one came while the
        start was on its way, the walk is stopped again)."""
        self._check_cancel("the start")
        self._command("start")
        if self._cancel.is_set():
            self._send("stop")
            self._check_cancel("the start")

    def _show(self, i: int, text: str, within: float = 0.0) -> None:
        n = len(self._lengths)
        frac = (i + min(max(within, 0.0), 1.0)) / n
        self.progress = CollectProgress(True, i, n, text, fraction=frac)

    def _episode(self, i: int, length: float) -> None:
        n = len(self._lengths)
        text = f"walk {i + 1}/{n} at {length:.2f} m"
        self._show(i, f"{text}: waiting for a stand...")
        self._wait(lambda s: s.mode in ("idle", "standing"), "a standing device", 30.0)
        self._command("set_step_length", value=length)
        with self._lock:
            self._rec = TickRecorder(FIELDS, capacity=round(self._episode_s * 1000) + 4000)
            self._step0 = self._last.step_index if self._last is not None else 0
            self.gaps = self.filled = self.max_gap = 0
        self._start()
        t0 = self._wait(lambda s: s.mode == "walking", "walking", 30.0).t
        share = self._episode_s / (self._episode_s + 2.0)  # the stop takes about 2 s more

        def walked(s: ExoState) -> None:
            self._show(i, f"{text}: {s.t - t0:.1f} / {self._episode_s:g} s", share * (s.t - t0)
                       / self._episode_s)  # fmt: skip

        self._wait(lambda s: s.t - t0 >= self._episode_s, "the episode's end", self._wall_timeout,
                   walked)  # fmt: skip
        self._show(i, f"{text}: stopping...", share)
        self._command("stop")
        self._wait(lambda s: s.mode in ("standing", "idle"), "the stand", 60.0)
        with self._lock:
            rec, self._rec = self._rec, None
        if self.max_gap > MAX_GAP_TICKS:
            raise FaultError(
                f"the state stream lost {self.max_gap} consecutive ticks during the walk at "
                f"{length:.2f} m (more than {MAX_GAP_TICKS}): lower the sim speed and collect again"
            )
        if self.filled > MAX_FILLED_FRACTION * rec.n:
            raise FaultError(
                f"{self.filled} of {rec.n} ticks of the walk at {length:.2f} m were lost on the "
                f"way (more than {MAX_FILLED_FRACTION:.0%}): lower the sim speed and collect again"
            )
        meta = self._meta(length)
        extra = {**meta.extra, "gaps": self.gaps, "ticks_interpolated": self.filled,
                 "max_gap_ticks": self.max_gap}  # fmt: skip
        path = self._store.episode_path(self._collection, i, length)
        rec.save(path, replace(meta, extra=extra))
        self.saved.append(f"{path.parent.name}/{path.stem}")

    def _run(self) -> None:
        n = len(self._lengths)
        try:
            for i, length in enumerate(self._lengths):
                self._episode(i, length)
            self.progress = CollectProgress(
                False, n, n, f"{n} walk(s) recorded: {self.saved}", fraction=1.0
            )
        except DdpcError as exc:
            with self._lock:
                self._rec = None
            self.progress = CollectProgress(
                False, len(self.saved), n, f"collection failed: {exc.message}", failed=True,
                fraction=len(self.saved) / n,
            )  # fmt: skip


def episode_meta(profile, step_length: float, step_duration: float, episode_s: float):
    """Metadata of a console-collected episode (kind "collection", 1 kHz ticks)."""
    gait = {"step_length": step_length, "step_duration": step_duration,
            "episode_duration": episode_s}  # fmt: skip
    return DatasetMeta.for_profile(
        profile, None, gait=gait, kind=COLLECTION_KIND, dt=0.001, extra={"source": "console"}
    )
