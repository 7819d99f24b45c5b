"""Run recordings: round trip, atomic writes, clear errors on malformed files."""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

from core.errors import DataError
from sim import atomic
from sim.dataset import DatasetMeta, TickRecorder, read_dataset, write_dataset
from sim.profile import load_profile
from sim.randomize import ModelRandomization


def _arrays(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return {"t": np.arange(n) * 1e-3, "q": rng.normal(size=(n, 19)), "stance": np.arange(n) % 2}


def test_round_trip_is_exact(tmp_path):
    meta = DatasetMeta.for_profile(load_profile("subject174_payload20"), ModelRandomization(7),
                                   gait={"step_length": 0.12, "step_duration": 1.0},
                                   extra={"controller": "nominal"})
    arrays = _arrays()
    path = write_dataset(tmp_path / "run", arrays, meta)
    assert path.name == "run.npz"
    back = read_dataset(path)
    assert back.meta == meta
    assert back.meta.payload == "load20 20 kg on pelvis" and back.meta.payload_mass == 20.0
    assert back.meta.seed == 7 and back.meta.gait["step_length"] == 0.12
    assert back.n_ticks == 50
    for name, a in arrays.items():
        np.testing.assert_array_equal(back.arrays[name], a)
        assert back.arrays[name].dtype == a.dtype
    compressed = write_dataset(tmp_path / "run_z.npz", arrays, meta, compress=True)
    np.testing.assert_array_equal(read_dataset(compressed).arrays["q"], arrays["q"])


def test_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "run.npz"
    meta = DatasetMeta(profile="default")
    write_dataset(path, _arrays(seed=1), meta)
    before = path.read_bytes()

    def broken_fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "fsync", broken_fsync)  # the one atomic writer
    with pytest.raises(OSError, match="disk full"):
        write_dataset(path, _arrays(seed=2), meta)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["run.npz"]  # no temp file left behind
    monkeypatch.undo()
    np.testing.assert_array_equal(read_dataset(path).arrays["q"], _arrays(seed=1)["q"])


@pytest.mark.parametrize(
    ("arrays", "needle"),
    [
        ({}, "at least one array"),
        ({"t": np.zeros(3), "q": np.zeros((4, 2))}, "same number of ticks"),
        ({"__meta__": np.zeros(3)}, "identifier without '__'"),
        ({"x": 3.0}, "tick axis"),
    ],
)
def test_bad_arrays(tmp_path, arrays, needle):
    with pytest.raises(DataError, match=needle):
        write_dataset(tmp_path / "x.npz", arrays, DatasetMeta(profile="default"))
    assert not (tmp_path / "x.npz").exists()


def test_numpy_values_in_metadata(tmp_path):
    meta = DatasetMeta("default", extra={"fell": np.bool_(True), "rtf": np.float32(2.5),
                                         "cop": np.array([0.01, -0.02])})
    back = read_dataset(write_dataset(tmp_path / "m.npz", _arrays(), meta)).meta
    assert back.extra == {"fell": True, "rtf": 2.5, "cop": [0.01, -0.02]}
    assert type(back.extra["fell"]) is bool


def test_bad_metadata(tmp_path):
    with pytest.raises(DataError, match="not JSON-serialisable"):
        write_dataset(tmp_path / "x.npz", _arrays(), DatasetMeta("default", extra={"f": object()}))
    nan = read_dataset(write_dataset(tmp_path / "n.npz", _arrays(),
                                     DatasetMeta("default", extra={"f": np.nan}))).meta
    assert np.isnan(nan.extra["f"])  # metrics over zero steps are NaN; they round-trip


def test_malformed_files(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        read_dataset(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(DataError, match="malformed"):
        read_dataset(junk)
    plain = tmp_path / "plain.npz"
    np.savez(plain, t=np.zeros(3))
    with pytest.raises(DataError, match="not an exo-ddpc dataset"):
        read_dataset(plain)
    good = write_dataset(tmp_path / "good.npz", _arrays(), DatasetMeta(profile="default"))
    with zipfile.ZipFile(good) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members["__meta__.npy"] = members["__meta__.npy"][:-5] + b"xxxxx"  # corrupt the JSON
    torn = tmp_path / "torn.npz"
    with zipfile.ZipFile(torn, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    with pytest.raises(DataError, match="malformed"):
        read_dataset(torn)


def test_tick_recorder_grows_and_saves(tmp_path):
    rec = TickRecorder({"t": (), "q": (3,)}, capacity=2)
    for k in range(5):
        rec.append(t=k * 0.001, q=np.full(3, k))
    arr = rec.arrays()
    assert rec.n == 5 and arr["q"].shape == (5, 3) and arr["q"][4].tolist() == [4, 4, 4]
    with pytest.raises(DataError, match="missing \\['q'\\]"):
        rec.append(t=1.0)
    back = read_dataset(rec.save(tmp_path / "r.npz", DatasetMeta(profile="default")))
    np.testing.assert_array_equal(back.arrays["t"], np.arange(5) * 0.001)
