"""ccrobot.frames: Recording round trip through HDF5, the loader refusing bad files, Frame
iteration order and sample-and-hold."""

from __future__ import annotations

import doctest
import json
import math

import h5py
import numpy as np
import pytest

import ccrobot.frames
from ccrobot.frames import (
    FORMAT,
    FORMAT_VERSION,
    Frame,
    Recording,
    Stream,
    read_recording,
    write_recording,
)


def _full_recording(seed: int = 0) -> Recording:
    """Every stream and every dataset of the schema, SI, with the schema's dtypes."""
    rng = np.random.default_rng(seed)
    n, m, k = 50, 4, 6
    t = np.arange(n) / 1000.0
    tm = 0.0005 + np.arange(m) * 0.01
    tk = np.linspace(0, 0.049, k)
    T = np.tile(np.eye(4), (m, 1, 1))
    T[:, :3, 3] = rng.normal(0, 0.01, (m, 3))
    Tk = np.tile(np.eye(4), (k, 1, 1))
    streams = {
        "command": Stream(t, {"capstan_travel": rng.normal(0, 1e-3, (n, 4)),
                              "travel": np.linspace(0, 3e-3, n),
                              "direction": np.ones(n, dtype=np.int8)}),
        "gauges": Stream(t, {"counts": rng.integers(0, 32767, (n, 8)).astype(np.int16),
                             "status": rng.integers(0, 2**16, (n, 8)).astype(np.uint16),
                             "tension": rng.normal(1, 0.1, (n, 8)),
                             "known_state": t < 0.01}),
        "reference": Stream(t, {"tension": rng.normal(1, 0.1, (n, 8))}),
        "encoder": Stream(t, {"capstan_travel": rng.normal(0, 1e-3, (n, 4)),
                              "counts": rng.integers(-1000, 1000, (n, 4))}),
        "ft": Stream(t, {"wrench": rng.normal(0, 1, (n, 6)),
                         "saturated": rng.random((n, 6)) < 0.1}),
        "tracker": Stream(tm, {"T_base_tip": T}),
        "truth": Stream(tk, {"travel": np.linspace(0, 3e-3, k),
                             "unloading": np.array([0, 0, 0, 1, 1, 1], dtype=bool),
                             "tension": rng.normal(1, 0.1, (k, 8)),
                             "T_base_tip": Tk,
                             "ring_position": rng.normal(0, 0.01, (k, 5, 3)),
                             "base_wrench": rng.normal(0, 1, (k, 6)),
                             "cable_length_change": rng.normal(0, 1e-4, (k, 8)),
                             "contact_force": rng.normal(0, 0.1, (k, 3)),
                             "contact_s": np.array([np.nan, 0.01, 0.01, 0.02, np.nan, 0.03]),
                             "contact_theta": rng.normal(0, 1, k),
                             "in_contact": np.array([0, 1, 1, 1, 0, 1], dtype=bool),
                             "status": np.array([0, 0, 1, 0, 0, 0])}),
        "estimate": Stream(t, {"force": rng.normal(0, 0.1, (n, 3)),
                               "force_std": np.full((n, 3), 0.01),
                               "s": rng.uniform(0, 0.04, n),
                               "s_low": np.full(n, 0.005), "s_high": np.full(n, 0.035),
                               "theta": rng.normal(0, 1, n),
                               "contact": rng.random(n) < 0.5,
                               "observable": rng.random(n) < 0.5,
                               "T_base_tip": np.tile(np.eye(4), (n, 1, 1)),
                               "status": rng.integers(0, 7, n),
                               "valid": rng.random(n) < 0.9,
                               "residual_force": rng.normal(0, 0.1, (n, 3)),
                               "force_cov": np.tile(np.eye(3) * 1e-4, (n, 1, 1))}),
    }
    return Recording("runtime_log", streams, {"seed": seed, "robot": "dual", "load_g": 25.0})


def test_round_trip_every_field(tmp_path):
    rec = _full_recording()
    path = write_recording(rec, tmp_path / "r.h5")
    back = read_recording(path, kind="runtime_log")
    assert back.kind == "runtime_log" and back.meta == rec.meta
    assert set(back.streams) == set(rec.streams) == set(ccrobot.frames.SCHEMA)
    for name, s in rec.streams.items():
        np.testing.assert_array_equal(back[name].time, s.time)
        assert set(back[name].data) == set(s.data) == set(ccrobot.frames.SCHEMA[name])
        for key, a in s.data.items():
            assert back[name][key].dtype == a.dtype, (name, key)
            np.testing.assert_array_equal(back[name][key], a)
    with h5py.File(path) as f:
        assert f.attrs["format"] == FORMAT and f.attrs["format_version"] == FORMAT_VERSION
        assert f["ft/wrench"].attrs["unit"] == "N, N m" and f["tracker/time"].attrs["unit"] == "s"
    assert not list(tmp_path.glob("*.tmp"))  # written through a temporary file, renamed


def test_arrays_are_private_read_only_copies():
    a = np.zeros((3, 8))
    s = Stream([0.0, 1.0, 2.0], {"tension": a})
    a[0, 0] = 5.0
    assert s["tension"][0, 0] == 0.0
    with pytest.raises(ValueError):
        s["tension"][0, 0] = 1.0


def _write(tmp_path, edit):
    path = write_recording(_full_recording(), tmp_path / "bad.h5")
    with h5py.File(path, "a") as f:
        edit(f)
    return path


def _replace(f, name, **kw):
    del f[name]
    f.create_dataset(name, **kw)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda f: f.attrs.__delitem__("format"), "no 'format' attribute"),
        (lambda f: f.attrs.__setitem__("format", "x"), "format = 'x'"),
        (lambda f: f.attrs.__setitem__("format_version", 7), "format_version 7 is not supported"),
        (lambda f: f.attrs.__setitem__("kind", "twin_session"), "kind = 'twin_session'"),
        (lambda f: _replace(f, "ft/wrench", data=np.zeros((50, 6), dtype="i4")),
         r"/ft/wrench: dtype kind 'i'"),
        (lambda f: _replace(f, "gauges/known_state", data=np.zeros(50)),
         r"/gauges/known_state: dtype kind 'f'"),
        (lambda f: _replace(f, "ft/wrench", data=np.zeros((50, 3))),
         r"/ft/wrench: shape \(50, 3\): must be \(n, 6\)"),
        (lambda f: _replace(f, "gauges/tension", data=np.zeros((50, 5))),
         r"/gauges/tension: shape \(50, 5\): must be \(n, 2\|4\|6\|8\)"),
        (lambda f: _replace(f, "ft/wrench", data=np.zeros((49, 6))), "must match"),
        (lambda f: f["ft"].create_dataset("torque", data=np.zeros(50)), "/ft/torque: unknown"),
        (lambda f: f.create_group("camera"), "/camera: unknown stream"),
        (lambda f: f["ft"].__delitem__("time"), "/ft/time: missing"),
        (lambda f: f["tracker/time"].__setitem__(2, 0.0), "strictly increasing"),
        (lambda f: f["tracker/time"].__setitem__(2, np.nan), "must be finite"),
        (lambda f: f.attrs.__setitem__("meta", "{not json"), "meta is not JSON"),
        (lambda f: f.__setitem__("tracker2", h5py.SoftLink("/tracker")), "SoftLink: links refused"),
    ],
)
def test_loader_refuses(tmp_path, edit, match):
    with pytest.raises(ValueError, match=match) as e:
        read_recording(_write(tmp_path, edit), kind="runtime_log")
    assert "bad.h5" in str(e.value)  # the message names the file


def test_loader_refuses_external_links_and_storage(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("w", data=np.zeros((50, 6)))
    raw = tmp_path / "raw.bin"
    np.zeros((50, 6)).tofile(raw)

    def ext_link(f):
        del f["ft/wrench"]
        f["ft/wrench"] = h5py.ExternalLink(str(other), "/w")

    def ext_storage(f):
        del f["ft/wrench"]
        f["ft"].create_dataset("wrench", shape=(50, 6), dtype="f8", external=[(str(raw), 0, 2400)])

    with pytest.raises(ValueError, match="ExternalLink: links refused"):
        read_recording(_write(tmp_path, ext_link))
    with pytest.raises(ValueError, match="uses external storage"):
        read_recording(_write(tmp_path, ext_storage))


def test_absurd_declared_size_is_refused_without_reading(tmp_path, monkeypatch):
    def huge(f):
        for name in list(f["gauges"]):
            del f["gauges"][name]
        f["gauges"].create_dataset("time", shape=(10**8,), dtype="f8", chunks=(4096,))
        f["gauges"].create_dataset("tension", shape=(10**8, 8), dtype="f8", chunks=(4096, 8))
        f["gauges"].create_dataset("counts", shape=(10**8, 8), dtype="f8", chunks=(4096, 8))
        f["ft"].create_dataset("saturated_x", shape=(10**12, 6), dtype="?", chunks=(4096, 6))

    path = _write(tmp_path, huge)
    assert path.stat().st_size < 10**6  # declared, never written
    read = h5py.Dataset.__getitem__

    def no_read(self, *a):
        raise AssertionError(f"read {self.name} before its shape was checked")

    monkeypatch.setattr(h5py.Dataset, "__getitem__", no_read)
    with pytest.raises(ValueError, match="/ft/saturated_x: unknown"):
        read_recording(path)
    monkeypatch.setattr(h5py.Dataset, "__getitem__", read)

    def too_big(f):
        del f["ft/saturated_x"]
        for name in ("time", "tension", "counts"):
            del f["gauges"][name]
        f["gauges"].create_dataset("time", shape=(2 * 10**9,), dtype="f8", chunks=(4096,))

    monkeypatch.setattr(h5py.Dataset, "__getitem__", no_read)
    path2 = tmp_path / "big.h5"
    path.rename(path2)
    with h5py.File(path2, "a") as f:
        too_big(f)
    with pytest.raises(ValueError, match=r"/gauges/time: 2000000000 samples: must lie in \[0, 1000000000\]"):
        read_recording(path2)
    with h5py.File(path2, "a") as f:
        del f["gauges/time"]
        f["gauges"].create_dataset("time", shape=(10**8,), dtype="f8", chunks=(4096,))
        f["gauges"].create_dataset("tension", shape=(10**8, 8), dtype="f8", chunks=(4096, 8))
    # 6.4 GB declared is within the schema's limits, but the file stores none of it
    with pytest.raises(ValueError, match=r"/gauges/tension: shape \(100000000, 8\) asks for "
                       r"6400000000 bytes but the file stores 0"):  # fmt: skip
        read_recording(path2)


def test_not_hdf5_and_missing(tmp_path):
    p = tmp_path / "x.h5"
    p.write_text("hello")
    with pytest.raises(ValueError, match="not an HDF5 file"):
        read_recording(p)
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "none.h5")


def test_frames_in_time_order_sample_and_hold():
    g = Stream([0.0, 0.001, 0.002, 0.003], {"tension": np.arange(32.0).reshape(4, 8),
                                           "known_state": np.array([1, 1, 0, 0], bool)})
    trk = Stream([0.0015, 0.0025], {"T_base_tip": np.tile(np.eye(4), (2, 1, 1))})
    truth = Stream([0.001], {"status": np.array([3])})
    rec = Recording("runtime_log", {"gauges": g, "tracker": trk, "truth": truth})
    frames = list(rec.frames())
    assert [f.time for f in frames] == [0.0, 0.001, 0.0015, 0.002, 0.0025, 0.003]
    assert all(isinstance(f, Frame) for f in frames)
    assert [f.stamps["gauges"] for f in frames] == [0.0, 0.001, 0.001, 0.002, 0.002, 0.003]
    assert math.isnan(frames[1].stamps["tracker"]) and frames[1].T_base_tip is None
    assert frames[2].stamps["tracker"] == 0.0015 and frames[3].stamps["tracker"] == 0.0015
    np.testing.assert_array_equal(frames[2].tension, g["tension"][1])  # held
    assert frames[0].truth is None and frames[5].truth["status"] == 3
    assert frames[1].known_state is True and frames[3].known_state is False
    assert frames[0].wrench is None and frames[0].capstan_travel is None
    # a clock stream: one frame per tracker sample, the latest gauge sample held
    clocked = list(rec.frames(clock="tracker"))
    assert [f.time for f in clocked] == [0.0015, 0.0025]
    np.testing.assert_array_equal(clocked[1].tension, g["tension"][2])
    with pytest.raises(ValueError, match="clock = 'ft'"):
        list(rec.frames(clock="ft"))


def test_frames_equal_the_stream_samples_of_a_full_recording():
    rec = _full_recording(3)
    frames = list(rec.frames())
    times = np.unique(np.concatenate([s.time for s in rec.streams.values()]))
    assert len(frames) == times.size
    for f in frames:
        i = np.searchsorted(rec["ft"].time, f.time, side="right") - 1
        np.testing.assert_array_equal(f.wrench, rec["ft"]["wrench"][i])
        np.testing.assert_array_equal(f.gauge_counts, rec["gauges"]["counts"][i])
        np.testing.assert_array_equal(f.tension_ref, rec["reference"]["tension"][i])


def test_bad_inputs():
    with pytest.raises(ValueError, match="strictly increasing"):
        Stream([0.0, 0.0])
    with pytest.raises(ValueError, match="first axis must be 2"):
        Stream([0.0, 1.0], {"tension": np.zeros((3, 8))})
    with pytest.raises(ValueError, match="unknown stream 'video'"):
        Recording("x", {"video": Stream([0.0])})
    with pytest.raises(ValueError, match=r"/tracker/T_base_tip: shape \(1, 3, 3\)"):
        Recording("x", {"tracker": Stream([0.0], {"T_base_tip": np.zeros((1, 3, 3))})})
    with pytest.raises(ValueError, match="JSON"):
        Recording("x", {}, {"a": object()})
    with pytest.raises(ValueError, match=r"Frame.wrench: shape \(3,\)"):
        Frame(0.0, wrench=np.zeros(3))
    with pytest.raises(ValueError, match="kind"):
        Recording("", {})


def test_doctests():
    result = doctest.testmod(ccrobot.frames)
    assert result.failed == 0 and result.attempted > 0


def test_bools_are_not_numbers_but_numpy_scalars_are():
    with pytest.raises(ValueError, match="Frame.time = True: must be a number"):
        Frame(True)
    assert Frame(np.float32(0.5)).time == 0.5
    with pytest.raises(ValueError, match="Stream.time: dtype bool"):
        Stream(np.array([False, True]))
    assert Stream(np.arange(3, dtype=np.int64)).time.dtype == float


def test_write_recording_is_atomic_and_marks_completion(tmp_path, monkeypatch):
    import os

    rec = Recording("runtime_log", {"gauges": Stream([0.0, 0.001], {"tension": np.zeros((2, 8))})})
    p = write_recording(rec, tmp_path / "r.h5")
    with h5py.File(p, "r") as f:
        assert f.attrs["complete"] and json.loads(f.attrs["n_samples"]) == {"gauges": 2}
    before = p.read_bytes()

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=r"cannot write '.*r\.h5': No space left"):
        write_recording(rec, p)
    assert p.read_bytes() == before and [q.name for q in tmp_path.iterdir()] == ["r.h5"]
