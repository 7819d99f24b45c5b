"""The planner's ``apply`` takes ids or content, never a path of the sender's machine (issue
15, item 5): the G snapshot travels as the bytes of its file in the setting's blob, a user
profile as its TOML text; a path is refused with the reason. The planner process may run on
another machine than the console (docs/provisioning.md), so a path would not even be there.
"""

import time

import numpy as np
import pytest

from bridge.client import BridgeClient
from bridge.planner_host import ConfigurablePlanner, encode_hyper, parse_apply
from bridge.planner_node import PlannerNode, PlannerNodeConfig
from bridge.session import free_port, listener, open_session
from bridge.testing import FakePlanner
from console.stack_profiles import ProfileBook
from core.errors import ConfigError
from core.hyper import Hyperparameters
from sim.dataset import DatasetMeta, write_dataset
from store.fitting import FitSpec
from store.folder import SNAPSHOT_KIND
from tests.waiting import wait_until

H = Hyperparameters()


def _snapshot_bytes(tmp_path, seed=0) -> tuple[bytes, np.ndarray]:
    """A G snapshot file of the default T_ini = 10, N = 20 (m = 4, p = 6), read as bytes."""
    m, p = 4, 6
    G = np.random.default_rng(seed).normal(size=(H.N * p, H.t_ini * (m + p) + H.N * m))
    spec = FitSpec(T=400, t_ini=H.t_ini, N=H.N, dt=0.02)
    meta = DatasetMeta(profile="default", kind=SNAPSHOT_KIND, dt=0.02,
                       extra={"spec": spec.as_dict(), "diagnostics": {"method": "pinv"},
                              "provenance": [], "m": m, "p": p})  # fmt: skip
    path = write_dataset(tmp_path / "g.npz", {"G": G}, meta)
    return path.read_bytes(), G


def test_apply_takes_g_by_content_and_refuses_a_path(tmp_path):
    blob, G = _snapshot_bytes(tmp_path)
    spec = parse_apply({"controller": "ddpc", "model_bytes": blob, **encode_hyper(H)})
    np.testing.assert_array_equal(spec.model.G, G)
    with pytest.raises(ConfigError, match="by content"):
        parse_apply({"controller": "ddpc", "model": str(tmp_path / "g.npz"), **encode_hyper(H)})
    with pytest.raises(ConfigError, match="needs an accepted G"):
        parse_apply({"controller": "ddpc", **encode_hyper(H)})
    with pytest.raises(Exception, match=r"malformed|not an exo-ddpc|not a G"):
        parse_apply({"controller": "ddpc", "model_bytes": b"not a snapshot"})


def test_apply_takes_a_profile_by_name_or_content_never_by_path(tmp_path):
    for bad in ("/bin/ls", "../sim/profiles/default", str(tmp_path / "p.toml")):
        with pytest.raises(ConfigError, match="shipped name"):
            parse_apply({"profile": bad})
    book = ProfileBook(tmp_path)
    light = book.info("default", 0.0)
    assert book.planner_args(light) == {"profile": "default"}
    heavy = book.planner_args(book.info("default", 10.0))
    assert set(heavy) == {"profile_toml"} and "/" not in heavy["profile_toml"].split("\n")[0]
    spec = parse_apply(heavy)
    want = book.load(book.info("default", 10.0))
    assert spec.profile.payload_mass == pytest.approx(want.payload_mass) and want.payload_mass > 0
    with pytest.raises(ConfigError, match="not valid TOML"):
        parse_apply({"profile_toml": "mass = = 3"})


def test_g_crosses_the_bridge_as_content(tmp_path):
    blob, G = _snapshot_bytes(tmp_path, seed=1)
    (tmp_path / "g.npz").unlink()  # the planner could not read a path even if it were sent
    built = []

    def factory(controller, hyper, model, profile, step_length):
        built.append((controller, model))  # the initial planner first (nominal, no G)
        return FakePlanner(source=controller)

    sess = open_session(listener(free_port()))
    node = PlannerNode(sess, ConfigurablePlanner(factory=factory), PlannerNodeConfig("d1"))
    node.start()
    client = BridgeClient(sess, "d1")
    try:
        res = client.configure_planner("apply", timeout=5.0, blob=blob, controller="ddpc",
                                       seq=1, **encode_hyper(H))  # fmt: skip
        assert res.acked and res.ok, res.message
        assert wait_until(lambda: built[-1][0] == "ddpc", timeout=10.0)
        np.testing.assert_array_equal(built[-1][1].G, G)
    finally:
        client.close()
        node.stop()
        time.sleep(0.05)
        sess.close()
