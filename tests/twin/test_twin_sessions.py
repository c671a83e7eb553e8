"""Session files: HDF5 round trip and the loader's errors."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from ccrobot.twin.sessions import TwinSession, load_session, write_session


def test_round_trip(quick_session, tmp_path):
    path = write_session(quick_session, tmp_path / "s.h5")
    s = load_session(path)
    assert s.meta["protocol"] == "A-0g" and s.meta["seed"] == 3
    assert s.meta["truth"]["steps_per_beam"] == quick_session.meta["truth"]["steps_per_beam"]
    for g, data in quick_session.streams.items():
        for name, arr in data.items():
            np.testing.assert_array_equal(s[g][name], arr)


def _corrupt(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


@pytest.mark.parametrize(
    "fn, msg",
    [
        (lambda f: f.attrs.__setitem__("format", "other"), "format"),
        (lambda f: f.attrs.__setitem__("format_version", 9), "format_version"),
        (lambda f: f.__delitem__("tracker"), "missing group /tracker"),
        (lambda f: f["ft"].__delitem__("force_N"), "missing dataset /ft/force_N"),
        (
            lambda f: (
                f["ft"].__delitem__("force_N"),
                f["ft"].create_dataset("force_N", data=np.zeros((3, 3))),
            ),
            "/ft/force_N",
        ),
        (lambda f: f["tracker"]["time_s"].__setitem__(1, -1.0), "strictly increasing"),
        (lambda f: f.attrs.__delitem__("robot"), "metadata robot"),
    ],
)
def test_bad_files(quick_session, tmp_path, fn, msg):
    path = write_session(quick_session, tmp_path / "bad.h5")
    _corrupt(path, fn)
    with pytest.raises(ValueError, match=msg):
        load_session(path)


def test_not_hdf5_and_missing(tmp_path):
    p = tmp_path / "x.h5"
    p.write_text("hello")
    with pytest.raises(ValueError, match="not an HDF5 file"):
        load_session(p)
    with pytest.raises(FileNotFoundError):
        load_session(tmp_path / "none.h5")


def test_constructor_validates(quick_session):
    streams = {g: dict(v) for g, v in quick_session.streams.items()}
    streams["gauges"]["tension_N"] = streams["gauges"]["tension_N"][:, :4]
    with pytest.raises(ValueError, match="tension_N"):
        TwinSession(quick_session.meta, streams)
