"""The console's link over the bridge (device node, planner node and client in-process, on
the fakes): start confirmed by the device walking, configurations confirmed by the planner's
own report, E-STOP and stop cancelling what is under way, stream buffers under load."""

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from bridge.client import BridgeClient
from bridge.exo_node import ExoNode, ExoNodeConfig
from bridge.planner_host import ConfigurablePlanner, encode_hyper
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import free_port, listener, open_session
from bridge.testing import FakeExoskeleton, FakePlanner
from console.stack_link import DeviceLink
from core.errors import ConfigError, FaultError, SolverError
from core.hyper import Hyperparameters
from core.hyper_fields import hyper_digest
from core.types import ExoState, Fault
from tests.waiting import wait_until


class _Planner(FakePlanner):
    """The fake planner, failing every solve while ``fail`` is set."""

    fail = False

    def plan(self, state):
        if self.fail:
            raise SolverError("toy QP infeasible", status="primal infeasible")
        return super().plan(state)


def _factory(built):
    def factory(controller, hyper, model, profile, step_length):
        if controller == "lip":
            raise ConfigError("toy LIP cannot be built for this profile")
        p = _Planner(n=hyper.N, dt=hyper.dt, source=controller)
        built.append(p)
        return p

    return factory


@pytest.fixture
def rig():
    session = open_session(listener(free_port()))
    fake = FakeExoskeleton()
    node = ExoNode(session, fake, ExoNodeConfig("d1", planner_timeout=2.0))
    stop = threading.Event()
    loop = threading.Thread(target=node.run, args=(stop,), daemon=True)
    loop.start()
    built: list = []
    planner = ConfigurablePlanner(factory=_factory(built))
    pnode = PlannerNode(session, planner, PlannerNodeConfig("d1"))
    pnode.start()
    client = BridgeClient(session, "d1")
    link = DeviceLink(client, start_timeout=1.5)
    assert wait_until(lambda: client.peer("planner").alive and client.latest_state() is not None)
    assert wait_until(lambda: link.in_force() is not None)
    yield SimpleNamespace(fake=fake, node=node, planner=planner, built=built, client=client,
                          link=link)  # fmt: skip
    link.close()
    client.close()
    pnode.stop()
    stop.set()
    loop.join(2.0)
    node.close()
    session.close()


def _args(h, controller="nominal"):
    return {"controller": controller, **encode_hyper(h)}


def test_start_succeeds_only_once_the_device_walks(rig):
    r = rig
    r.planner.current.fail = True  # the planner solves nothing: no plan reaches the device
    assert wait_until(lambda: r.node.gate.last.t_end < r.node.t_now)  # the last plan ran out
    res = r.client.send("start")
    assert res.ok and res.message.startswith("armed")  # what the old console reported as OK
    r.client.send("stop")
    with pytest.raises(FaultError) as err:
        r.link.start(r.link.epoch)
    msg = err.value.message
    assert "did not walk within 1.5 s" in msg and "failed solves" in msg and "disarmed" in msg
    assert "toy QP infeasible" in msg  # the planner's own last solve error
    r.planner.current.fail = False  # plans flow again: the device must not walk off by itself
    time.sleep(0.3)
    assert r.fake.mode == "idle" and not r.node.armed
    assert r.link.start(r.link.epoch).startswith("armed")
    assert r.client.latest_state().mode == "walking"


def test_start_refused_by_name_when_a_fault_is_latched(rig):
    r = rig
    r.link.estop()
    assert wait_until(lambda: r.client.latest_state().faults & Fault.ESTOP)
    with pytest.raises(FaultError, match=r"ESTOP latched: press \*Reset faults\* first"):
        r.link.start(r.link.epoch)


def test_stop_or_estop_cancel_a_start_under_way(rig):
    r = rig
    epoch = r.link.epoch  # the operator pressed start...
    r.link.stop()  # ...and stop before the start went out
    with pytest.raises(FaultError, match="stop or E-STOP pressed meanwhile"):
        r.link.start(epoch)
    assert r.fake.mode == "idle"
    r.planner.current.fail = True  # the start waits for a plan that never comes
    assert wait_until(lambda: r.node.gate.last.t_end < r.node.t_now)
    errors = []

    def start():
        try:
            r.link.start(r.link.epoch)
        except FaultError as exc:
            errors.append(exc.message)

    t = threading.Thread(target=start)
    t.start()
    assert wait_until(lambda: r.node.armed)
    r.link.estop()
    t.join(5.0)
    assert errors == ["stop or E-STOP pressed while starting: the device was stopped"]
    r.planner.current.fail = False
    time.sleep(0.3)
    # armed, never walked: it stands with the E-STOP latched
    assert r.fake.mode == "idle" and r.client.latest_state().faults & Fault.ESTOP


def test_configure_waits_for_the_planner_report(rig):
    r = rig
    h = Hyperparameters().replace(N=25)
    got = r.link.configure(("nominal", "", hyper_digest(h)), 10.0, **_args(h))
    assert (got.state, got.controller, got.digest) == ("applied", "nominal", hyper_digest(h))
    assert r.built[-1].n == 25 and r.planner.current is r.built[-1]  # swapped in before the return
    with pytest.raises(FaultError, match="not the requested"):  # a report that differs
        r.link.configure(("lip-mpc", "", hyper_digest(h)), 10.0, **_args(h))


def test_a_failed_background_build_is_reported_and_changes_nothing(rig):
    """Regression: the r.planner acknowledged a setting, then its background build failed and
    only ``last_error`` knew (the console said OK)."""
    r = rig
    h = Hyperparameters()
    r.link.configure(("nominal", "", hyper_digest(h)), 10.0, **_args(h))
    running = r.planner.current
    res = r.client.configure_planner("apply", seq=99, **_args(h, "lip"))
    assert res.ok  # accepted: the build runs in the background...
    assert wait_until(lambda: r.link.in_force().seq == 99 and r.link.in_force().state == "failed")
    with pytest.raises(ConfigError, match="could not build it: toy LIP cannot be built"):
        r.link.configure(("lip", "", hyper_digest(h)), 10.0, **_args(h, "lip"))
    rep = r.link.in_force()
    assert rep.state == "failed" and rep.controller == "nominal"  # the old one runs on
    assert r.planner.current is running and r.planner.last_error.startswith("toy LIP")
    with pytest.raises(ConfigError, match="must be a positive integer"):  # refused at once
        r.link.configure(("nominal", "", ""), 10.0, **{**_args(h), "N": -1})


def test_stream_buffers_survive_concurrent_pumps_and_drains():
    """The pump (receiving) and the refresh thread (draining) hammer the same buffers: no
    error, nothing lost, nothing twice."""

    class Client:
        def __init__(self):
            self.n = 0
            self.lock = threading.Lock()

        def drain_states(self):
            with self.lock:
                out = [ExoState(t=(self.n + k) * 1e-3, seq=self.n + k) for k in range(50)]
                self.n += 50
            return out

        def drain_plans(self):
            return []

    client = Client()
    link = DeviceLink(client, history=10**7)  # its own pump thread runs too
    got: list[int] = []
    errors: list[BaseException] = []
    stop = threading.Event()

    def pump():
        while not stop.is_set():
            link.pump()

    def drain():
        try:
            while not stop.is_set():
                got.extend(s.seq for s in link.drain_states())
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=f) for f in (pump, pump, drain, drain)]
    for t in threads:
        t.start()
    time.sleep(1.5)
    stop.set()
    for t in threads:
        t.join(5.0)
    link.close()
    got.extend(s.seq for s in link.drain_states())
    assert not errors
    seqs = np.sort(np.array(got))
    assert len(seqs) == client.n and np.array_equal(seqs, np.arange(client.n))
