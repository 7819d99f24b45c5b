"""Collection walks driven over the bridge: command the device, record what it reports.

One episode per step length: set the step length, start, walk ``episode_s`` of device time,
stop, wait for the stand. The device's own state stream (as the console receives it) is
recorded in the ``sim.collect`` episode format, so ``ddpc fit`` and the console read the
same files. Runs in its own thread; progress is a :class:`CollectProgress`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

from console.backend import CollectProgress
from console.stack_data import DataStore
from core.errors import DdpcError, FaultError
from core.types import ExoState
from sim.collect import COLLECTION_KIND, FIELDS
from sim.dataset import DatasetMeta, TickRecorder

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
        self.gaps = 0
        """States lost on the way during the current episode [-]."""
        self._last: ExoState | None = None
        self.progress = CollectProgress(True, 0, len(self._lengths), "starting...")
        self.saved: list[str] = []
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, name="collect", daemon=True)
        self._thread.start()

    def tap(self, states: list[ExoState]) -> None:
        """Feeds states as the backend receives them (any thread)."""
        with self._lock:
            if states:
                self._last = states[-1]
            rec = self._rec
            if rec is None:
                self._seq = states[-1].seq if states else self._seq
                return
            for s in states:
                if self._seq >= 0 and s.seq != self._seq + 1:
                    self.gaps += 1
                self._seq = s.seq
                rec.append(t=s.t, stance=s.stance, phase=s.phase,
                           step_index=s.step_index - self._step0,
                           walking=float(s.mode == "walking"), mu=s.mu, eta=s.eta)  # fmt: skip

    def cancel(self) -> None:
        """Stops after the current episode's stop command (e-stop, shutdown)."""
        self._cancel.set()

    @property
    def running(self) -> bool:
        """Whether the thread is still working."""
        return self._thread.is_alive()

    def _wait(self, cond: Callable[[ExoState], bool], what: str, timeout: float) -> ExoState:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._cancel.is_set():
                raise FaultError(f"collection cancelled while waiting for {what}")
            st = self._last
            if st is not None and st.mode == "fallen":
                raise FaultError("the device fell during collection; reset and retry shorter steps")
            if st is not None and cond(st):
                return st
            time.sleep(0.01)
        raise FaultError(f"collection timed out waiting for {what}")

    def _command(self, kind: str, **kw: float) -> None:
        ok, msg = self._send(kind, **kw)
        if not ok:
            raise FaultError(f"the device refused {kind}: {msg}")

    def _episode(self, i: int, length: float) -> None:
        n = len(self._lengths)
        self.progress = CollectProgress(True, i, n, f"walk {i + 1}/{n} at {length:.2f} m...")
        self._wait(lambda s: s.mode in ("idle", "standing"), "a standing device", 30.0)
        self._command("set_step_length", value=length)
        with self._lock:
            self._rec = TickRecorder(FIELDS, capacity=round(self._episode_s * 1000) + 4000)
            self._step0 = self._last.step_index if self._last is not None else 0
            self.gaps = 0
        self._command("start")
        t0 = self._wait(lambda s: s.mode == "walking", "walking", 30.0).t
        self._wait(lambda s: s.t - t0 >= self._episode_s, "the episode's end", self._wall_timeout)
        self._command("stop")
        self._wait(lambda s: s.mode in ("standing", "idle"), "the stand", 60.0)
        with self._lock:
            rec, self._rec = self._rec, None
        if self.gaps:
            raise FaultError(
                f"{self.gaps} gap(s) in the state stream during the walk at {length:.2f} m: the "
                "episode is not on a uniform 1 kHz grid; lower the sim speed and collect again"
            )
        path = self._store.episode_path(self._collection, i, length)
        rec.save(path, self._meta(length))
        self.saved.append(f"{path.parent.name}/{path.stem}")

    def _run(self) -> None:
        n = len(self._lengths)
        try:
            for i, length in enumerate(self._lengths):
                self._episode(i, length)
            self.progress = CollectProgress(False, n, n, f"{n} walk(s) recorded: {self.saved}")
        except DdpcError as exc:
            with self._lock:
                self._rec = None
            self.progress = CollectProgress(
                False, len(self.saved), n, f"collection failed: {exc.message}", failed=True
            )


def episode_meta(profile, step_length: float, step_duration: float, episode_s: float):
    """Metadata of a console-collected episode (kind "collection", 1 kHz ticks)."""
    gait = {"step_length": step_length, "step_duration": step_duration,
            "episode_duration": episode_s}  # fmt: skip
    return DatasetMeta.for_profile(
        profile, None, gait=gait, kind=COLLECTION_KIND, dt=0.001, extra={"source": "console"}
    )
