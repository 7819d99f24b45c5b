"""Page updates from the console's threads while a client is connected (no browser: a
websocket client of the page's own protocol).

Viser's message buffer calls ``asyncio.Event.set()`` from the updating thread; that walks
the event's waiter deque while the event loop thread removes the waiter it just woke, which
raised ``RuntimeError: deque mutated during iteration`` in the console's refresh thread
(18 failed refreshes in three sessions). The race is made certain here by a pause inside
the loop's ``call_soon`` when it is called from another thread, right where that thread is
preempted in the failing case.
"""

import asyncio
import contextlib
import threading
import time

import pytest
import viser
from websockets.sync.client import connect

from console import viser_events


@pytest.fixture(params=["viser as is", "console's events"])
def server(request, monkeypatch):
    if request.param == "viser as is":
        monkeypatch.setattr(viser_events.amb.AsyncMessageBuffer, "__init__",
                            viser_events._ORIGINAL_INIT)  # fmt: skip
    else:
        monkeypatch.setattr(viser_events.amb.AsyncMessageBuffer, "__init__", viser_events._init)
    srv = viser.ViserServer(host="127.0.0.1", port=18870, verbose=False)
    yield request.param, srv
    srv.stop()


def _slow_foreign_call_soon(loop: asyncio.AbstractEventLoop, loop_thread: int) -> None:
    original = loop.call_soon

    def call_soon(*args, **kwargs):
        handle = original(*args, **kwargs)
        if threading.get_ident() != loop_thread:
            time.sleep(0.05)  # preempted here: the loop runs the woken waiter meanwhile
        return handle

    loop.call_soon = call_soon


def test_page_updates_from_another_thread_with_a_client_connected(server):
    variant, srv = server
    buffer = srv._websock_server._broadcast_buffer
    loop = buffer.event_loop
    loop_thread = asyncio.run_coroutine_threadsafe(_thread_id(), loop).result(10.0)
    _slow_foreign_call_soon(loop, loop_thread)
    md = srv.gui.add_markdown("start")
    stop = threading.Event()
    url = f"ws://127.0.0.1:{srv.get_port()}"

    def client():
        with connect(url, subprotocols=[f"viser-v{viser.__version__}"]) as ws:
            while not stop.is_set():
                with contextlib.suppress(TimeoutError):
                    ws.recv(timeout=0.2)

    async def traffic():  # a browser's camera and input messages keep the loop awake
        while not stop.is_set():
            await asyncio.sleep(0.001)

    asyncio.run_coroutine_threadsafe(traffic(), loop)
    reader = threading.Thread(target=client, daemon=True)
    reader.start()
    time.sleep(1.0)  # connected: the page's sender now waits on the buffer's event
    errors = []

    def refresh():  # as the console's refresh thread sets a status line
        for i in range(20):
            try:
                md.content = f"status {i}"
            except RuntimeError as exc:
                errors.append(str(exc))
            time.sleep(0.1)  # the sender drains, clears the event and waits again

    t = threading.Thread(target=refresh)
    t.start()
    t.join(60.0)
    stop.set()
    reader.join(5.0)
    if variant == "viser as is":
        assert "deque mutated during iteration" in errors  # the defect, reproduced
    else:
        assert errors == []
        assert md.content == "status 19"


async def _thread_id() -> int:
    return threading.get_ident()


def test_console_refresh_survives_a_connected_client(tmp_path):
    """Regression: the console's refresh thread failed with the deque error (then paused 1 s
    and showed it in the status line) while a page was open."""
    from console.app import ConsoleApp, ConsoleConfig
    from console.fake_backend import FakeBackend
    from console.session import ConsoleSession

    be = FakeBackend(speed=2.0, data_dir=tmp_path)
    session = ConsoleSession(be)
    app = ConsoleApp(session, ConsoleConfig(port=18875, view_hz=20.0, panel_hz=20.0))
    stop = threading.Event()
    try:
        buffer = app.server._websock_server._broadcast_buffer
        loop = buffer.event_loop
        loop_thread = asyncio.run_coroutine_threadsafe(_thread_id(), loop).result(10.0)
        _slow_foreign_call_soon(loop, loop_thread)

        async def traffic():
            while not stop.is_set():
                await asyncio.sleep(0.001)

        asyncio.run_coroutine_threadsafe(traffic(), loop)
        url = f"ws://127.0.0.1:{app.port}"
        with connect(url, subprotocols=[f"viser-v{viser.__version__}"]) as ws:
            end = time.monotonic() + 8.0
            while time.monotonic() < end:
                with contextlib.suppress(TimeoutError):
                    ws.recv(timeout=0.2)
    finally:
        stop.set()
        app.close()
        be.close()
    failed = [m for m in session.log if m.startswith("console refresh failed")]
    assert not failed, failed
