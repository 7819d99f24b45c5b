"""Makes Viser's message buffers safe to write from the console's own threads.

Viser 1.1's ``AsyncMessageBuffer.push`` calls ``message_event.set()`` on an ``asyncio.Event``
from whatever thread sets a GUI or scene value. ``asyncio.Event.set`` walks the event's
waiter deque in Python while the event loop thread adds and removes waiters, so a page
update from the refresh thread raised ``RuntimeError: deque mutated during iteration``
whenever a browser was connected (18 failed refreshes in three sessions; reproduced by
:mod:`tests.test_console_viser_events`). :func:`install` gives every buffer an event whose
``set`` from another thread only marks it set (what the buffer reads at once) and leaves
waking the waiters to the loop (``call_soon_threadsafe``), as asyncio requires.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading

from viser.infra import _async_message_buffer as amb

_ORIGINAL_INIT = amb.AsyncMessageBuffer.__init__


class LoopEvent(asyncio.Event):
    """An ``asyncio.Event`` that any thread may ``set``; waiters are woken on its loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._owner = loop
        self._loop_thread: int | None = None

    async def wait(self) -> bool:
        self._loop_thread = threading.get_ident()
        return await super().wait()

    def set(self) -> None:
        if self._loop_thread in (None, threading.get_ident()):
            super().set()  # on the loop (or before any waiter): asyncio's own path
            return
        self._value = True  # read at once by the buffer's synchronous logic
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody waits any more
            self._owner.call_soon_threadsafe(self._wake)

    def _wake(self) -> None:
        if self._value:
            self._value = False
            super().set()


def _init(self, *args, **kwargs) -> None:
    _ORIGINAL_INIT(self, *args, **kwargs)
    self.message_event = LoopEvent(self.event_loop)
    self.flush_event = LoopEvent(self.event_loop)


def install() -> None:
    """Patches :class:`viser.infra.AsyncMessageBuffer` (idempotent; before the server starts)."""
    if amb.AsyncMessageBuffer.__init__ is not _init:
        amb.AsyncMessageBuffer.__init__ = _init
