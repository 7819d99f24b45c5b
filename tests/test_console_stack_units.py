"""The real-stack backend's pieces without processes: hyperparameter mapping, profiles,
the data folder and G fit, the swappable planner and the bridge-driven collection."""

import numpy as np
import pytest

from bridge.planner_switch import SwitchingPlanner
from console.backend import DatasetInfo
from console.stack_collect import CollectionRun, episode_meta
from console.stack_data import DataStore
from console.stack_profiles import ProfileBook, to_toml
from core.errors import ConfigError
from core.hyper import Hyperparameters
from core.hyper_fields import apply_changes, flat_hyper
from core.synthetic import random_lti, simulate_lti
from core.types import ExoState, PlanSegment
from sim.collect import FIELDS
from sim.dataset import DatasetMeta, write_dataset
from sim.profile import load_profile


def test_flat_hyper_round_trip_and_rejection():
    h = Hyperparameters()
    flat = flat_hyper(h)
    assert flat["T"] == 400 and flat["T_ini"] == 10 and flat["N"] == 20
    assert flat["Q"] == (200.0, 200.0, 1.0, 200.0, 200.0, 1.0) and len(flat["R"]) == 4
    h2 = apply_changes(h, {"N": 25, "Q": (1.0,) * 6})
    assert (h2.N, flat_hyper(h2)["Q"]) == (25, (1.0,) * 6)
    with pytest.raises(ConfigError, match="positive integer"):
        apply_changes(h, {"N": -3})
    with pytest.raises(ConfigError, match="T=400 is too small"):
        apply_changes(h, {"N": 200})
    with pytest.raises(ConfigError, match="unknown hyperparameter"):
        apply_changes(h, {"horizon": 3})
    with pytest.raises(ConfigError, match="positive definite"):
        apply_changes(h, {"R": (1.0, 1.0, 0.0, 1.0)})


def test_payload_profile_is_written_and_reads_back(tmp_path):
    book = ProfileBook(tmp_path)
    info = book.info("default", 12.5)
    path = book.path(info)
    p = load_profile(path)
    assert p.name == "default+12.5kg" and p.payload_mass == 12.5
    assert p.height == load_profile("default").height
    assert load_profile(tmp_path / "x.toml") if (tmp_path / "x.toml").write_text(to_toml(p)) else 0
    assert book.path(book.info("default", 0.0)) == "default"
    with pytest.raises(ConfigError, match="unknown profile"):
        book.info("nobody", 0.0)
    with pytest.raises(ConfigError, match="payload must lie"):
        book.info("default", 90.0)


class _Counting:
    def __init__(self, source):
        self.source, self.seen = source, []

    def observe(self, st):
        self.seen.append(st.seq)

    def plan(self, st):
        return PlanSegment(st.t, 0.02, np.zeros((2, 6)), np.zeros((2, 4)), source=self.source)


def test_switching_planner_warms_up_the_new_planner():
    sw = SwitchingPlanner(_Counting("nominal"), history=3)
    for k in range(5):
        sw.observe(ExoState(t=k * 0.001, seq=k))
    new = _Counting("ddpc")
    sw.swap(new)
    assert new.seen == [2, 3, 4] and sw.source == "ddpc" and sw.swaps == 1
    assert sw.plan(ExoState(t=1.0)).source == "ddpc"


def _episode(store, u, y, length, step_index, collection="c1", index=0):
    n = len(u)
    arrays = {"t": np.arange(n) * 0.001, "stance": np.zeros(n), "phase": np.zeros(n),
              "step_index": step_index, "walking": np.ones(n), "mu": u, "eta": y}  # fmt: skip
    meta = DatasetMeta(profile="default", kind="collection", dt=0.001,
                       gait={"step_length": length})  # fmt: skip
    path = store.episode_path(collection, index, length)
    write_dataset(path, arrays, meta)
    return f"{collection}/{path.stem}"


def test_fit_from_the_data_folder_on_an_lti_system(tmp_path):
    """Exact LTI data: rank m*L, held-out prediction exact, snapshot reloads identically."""
    sys = random_lti(n=4, m=4, p=6, seed=3)
    rng = np.random.default_rng(3)
    u = rng.normal(0.0, 1.0, (600, 4))
    y = simulate_lti(sys, u, np.zeros(4))
    store = DataStore(tmp_path)
    # 1 kHz ticks holding each sample over the 20 ticks ending at its sample tick: the
    # resampler (CoP averaged over the last dt, eta at the tick) sees exactly (u, y).
    hold = np.minimum((np.arange(12000) + 19) // 20, 599)
    ds = _episode(store, u[hold], y[hold], 0.12, np.full(12000, 2.0))
    assert [d.id for d in store.datasets()] == [ds] == ["c1/00_L0.120"]
    r = store.fit([ds], Hyperparameters(ridge=1e-8))
    assert (r.id, r.rank, r.rank_required, r.T, r.N, r.dt) == ("G001", 120, 120, 400, 20, 0.02)
    assert r.exciting and r.heldout_rmse < 1e-6 * np.std(y)  # exact up to the 1e-8 ridge
    fresh = DataStore(tmp_path)  # read back from the files, as after a restart
    assert fresh.models() == [r] and fresh.new_model_id() == "G002"
    G = fresh.load_model("G001").G
    assert G.shape == (6 * 20, 10 * 10 + 4 * 20)
    # The Model tab's predictor reaches the fit and comes back in the report and snapshot.
    rc = store.fit([ds], Hyperparameters(ridge=1e-8), "causal")
    assert rc.predictor == "causal" and rc.noncausality == 0.0 and r.noncausality > 0.0
    assert DataStore(tmp_path).models()[-1] == rc
    with pytest.raises(ConfigError, match="unknown dataset"):
        store.fit(["nope"], Hyperparameters())
    with pytest.raises(ConfigError, match="unknown G snapshot"):
        store.load_model("G999")


def test_fit_refuses_too_little_data(tmp_path):
    store = DataStore(tmp_path)
    rng = np.random.default_rng(0)
    ds = _episode(store, rng.normal(size=(4000, 4)), rng.normal(size=(4000, 6)), 0.1,
                  np.full(4000, 2.0))  # fmt: skip
    from core.errors import DataError

    with pytest.raises(DataError, match=r"samples at dt=0.02 s but T=400 are needed"):
        store.fit([ds], Hyperparameters())


class _Device:
    """Answers commands like the device node and produces the states it would report."""

    def __init__(self):
        self.log, self.mode, self.t, self.seq = [], "standing", 0.0, 0

    def send(self, kind, **kw):
        self.log.append(kind)
        if kind == "start":
            self.mode = "walking"
        elif kind == "stop":
            self.mode = "standing"
        return True, "ok"

    def states(self, n):
        out = []
        for _ in range(n):
            self.seq += 1
            self.t += 0.001
            out.append(
                ExoState(t=self.t, seq=self.seq, mode=self.mode, step_index=self.seq // 1000)
            )
        return out


def test_collection_over_commands_records_episodes(tmp_path):
    dev, store = _Device(), DataStore(tmp_path)
    profile = load_profile("default")
    run = CollectionRun(dev.send, store, [0.10, 0.15], 6.0,
                        lambda L: episode_meta(profile, L, 1.0, 6.0))  # fmt: skip
    import time

    while run.running:
        run.tap(dev.states(200))
        time.sleep(0.002)
    assert not run.progress.failed, run.progress.message
    assert dev.log == ["set_step_length", "start", "stop"] * 2
    infos = store.datasets()
    assert [d.id.split("/")[1] for d in infos] == ["00_L0.100", "01_L0.150"]
    assert all(isinstance(d, DatasetInfo) and d.samples >= 6000 for d in infos)
    assert set(FIELDS) <= set(np.load(store.dataset_path(infos[0].id)).files)
    from core.errors import NotPersistentlyExciting

    with pytest.raises(NotPersistentlyExciting, match="not persistently exciting"):
        store.fit([d.id for d in infos], Hyperparameters())  # the fake walked with mu = 0


@pytest.mark.parametrize("lost, ok", [(3, True), (45, False), (101, False)])
def test_collection_fills_short_gaps_and_refuses_long_ones(tmp_path, lost, ok):
    dev, store = _Device(), DataStore(tmp_path)
    profile = load_profile("default")
    run = CollectionRun(dev.send, store, [0.10], 6.0, lambda L: episode_meta(profile, L, 1, 6))
    import time

    from sim.dataset import read_dataset

    k = 0
    while run.running:
        states = dev.states(400)
        every = lost <= 45 or k == 5  # a long gap happens once, short ones in every batch
        run.tap(states[:100] + states[100 + lost :] if every else states)  # lost on the way
        k += 1
        time.sleep(0.002)
    assert run.progress.failed != ok, run.progress.message
    if not ok:  # 101 in a row is too long; 45 of every 400 is too many
        why = "lost 101 consecutive ticks" if lost == 101 else "lost on the way (more than 10%)"
        assert why in run.progress.message and store.datasets() == []
        return
    data = read_dataset(store.dataset_path(store.datasets()[0].id))
    t = data.arrays["t"]
    np.testing.assert_allclose(np.diff(t), 0.001, atol=1e-9)  # a uniform grid again
    assert data.meta.extra["max_gap_ticks"] == lost and data.meta.extra["gaps"] >= 1


def test_a_presets_g_file_is_imported_once_by_content(tmp_path):
    """A preset's G goes back into models/: the same bytes reuse their snapshot, other bytes
    get a new id; a file that is not a G snapshot is refused."""
    from core.errors import DataError
    from store.presets import PresetState, PresetStore

    sys = random_lti(n=4, m=4, p=6, seed=3)
    u = np.random.default_rng(3).normal(0.0, 1.0, (600, 4))
    y = simulate_lti(sys, u, np.zeros(4))
    store = DataStore(tmp_path / "a")
    hold = np.minimum((np.arange(12000) + 19) // 20, 599)
    ds = _episode(store, u[hold], y[hold], 0.12, np.full(12000, 2.0))
    r = store.fit([ds], Hyperparameters())
    g = store.snapshot_file(r.id)
    assert g is not None and store.snapshot_file("G999") is None
    assert store.import_snapshot(g) == r.id  # same bytes: the same snapshot
    p = PresetStore(tmp_path / "presets").save("anna", PresetState("default", 0.0, "ddpc"), g)
    other = DataStore(tmp_path / "b")  # another data folder (another machine)
    new_id = other.import_snapshot(p.g_path)
    assert new_id == "G001" and [m.id for m in other.models()] == ["G001"]
    np.testing.assert_array_equal(other.load_model(new_id).G, store.load_model(r.id).G)
    bogus = tmp_path / "bogus.npz"
    bogus.write_bytes(b"not a snapshot")
    with pytest.raises(DataError):
        other.import_snapshot(bogus)
