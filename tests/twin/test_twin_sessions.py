"""Twin session files: HDF5 round trip (format 2, SI), format-1 files, the loader's errors."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from ccrobot.twin.sessions import OPTIONAL, load_session, make_session, write_session


def _streams(rec):
    return {g: {"time": s.time, **s.data} for g, s in rec.streams.items()}


def test_round_trip(quick_session, tmp_path):
    path = write_session(quick_session, tmp_path / "s.h5")
    s = load_session(path)
    assert s.meta["protocol"] == "A-0g" and s.meta["seed"] == 3
    assert s.meta["truth"]["steps_per_beam"] == quick_session.meta["truth"]["steps_per_beam"]
    for g, data in _streams(quick_session).items():
        for name, arr in data.items():
            np.testing.assert_array_equal(s[g][name], arr)
            assert s[g][name].dtype == arr.dtype


def _corrupt(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


def _drop_meta(f, key):
    meta = json.loads(f.attrs["meta"])
    del meta[key]
    f.attrs["meta"] = json.dumps(meta)


@pytest.mark.parametrize(
    "fn, msg",
    [
        (lambda f: f.attrs.__setitem__("format", "other"), "format"),
        (lambda f: f.attrs.__setitem__("format_version", 9), "format_version"),
        (lambda f: f.__delitem__("tracker"), "missing stream /tracker"),
        (lambda f: f["ft"].__delitem__("wrench"), "missing dataset /ft/wrench"),
        (
            lambda f: (
                f["ft"].__delitem__("wrench"),
                f["ft"].create_dataset("wrench", data=np.zeros((3, 3))),
            ),
            "/ft/wrench",
        ),
        (lambda f: f["tracker"]["time"].__setitem__(1, -1.0), "strictly increasing"),
        (lambda f: _drop_meta(f, "robot"), "metadata robot"),
    ],
)
def test_bad_files(quick_session, tmp_path, fn, msg):
    path = write_session(quick_session, tmp_path / "bad.h5")
    _corrupt(path, fn)
    with pytest.raises(ValueError, match=msg):
        load_session(path)


def _set(f, name, edit):
    a = f[name][()]
    edit(a)
    f[name][...] = a


@pytest.mark.parametrize(
    "edit, msg",
    [
        (lambda f: _set(f, "gauges/tension", lambda a: a.__setitem__((7, 2), -50.0)),
         r"/gauges/tension\[7, 2\] = -50 N \(cable C3 at .* s\): must lie in \[-0.5, 1000\] N "
         r"\(1 samples outside"),
        (lambda f: _set(f, "gauges/tension", lambda a: a.__setitem__(slice(None), 1e300)),
         r"= 1e\+300 N .*must lie in \[-0.5, 1000\] N"),
        (lambda f: _set(f, "ft/wrench", lambda a: a.__setitem__(slice(None), np.nan)),
         "/ft/wrench: all .* samples are NaN or infinite"),
        (lambda f: _set(f, "gauges/tension", lambda a: a.__setitem__(slice(None), np.inf)),
         "/gauges/tension: all .* samples are NaN or infinite"),
    ],
)  # fmt: skip
def test_impossible_measurements_are_refused(quick_session, tmp_path, edit, msg):
    path = write_session(quick_session, tmp_path / "bad.h5")
    _corrupt(path, edit)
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
    streams = _streams(quick_session)
    streams["gauges"]["tension"] = streams["gauges"]["tension"][:, :4]
    with pytest.raises(ValueError, match="tension"):
        make_session(quick_session.meta, streams)


def _write_format1(rec, path):
    """The layout written before format 2 (mm, N mm, per-quantity datasets)."""
    mm = 1e3
    s = _streams(rec)
    T_trk, T_tru = s["tracker"]["T_base_tip"], s["truth"]["T_base_tip"]
    groups = {
        "command": {
            "time_s": s["command"]["time"],
            "capstan_travel_mm": s["command"]["capstan_travel"] * mm,
            "travel_mm": s["command"]["travel"] * mm,
            "direction": s["command"]["direction"],
        },
        "gauges": {
            "time_s": s["gauges"]["time"],
            "tension_N": s["gauges"]["tension"],
            "known_state": s["gauges"]["known_state"],
            "counts": s["gauges"]["counts"],
            "status": s["gauges"]["status"],
        },
        "encoder": {
            "time_s": s["encoder"]["time"],
            "capstan_travel_mm": s["encoder"]["capstan_travel"] * mm,
            "counts": s["encoder"]["counts"],
        },
        "ft": {
            "time_s": s["ft"]["time"],
            "force_N": s["ft"]["wrench"][:, :3],
            "moment_Nmm": s["ft"]["wrench"][:, 3:] * mm,
            "saturated": s["ft"]["saturated"],
        },
        "tracker": {
            "time_s": s["tracker"]["time"],
            "tip_position_mm": T_trk[:, :3, 3] * mm,
            "tip_rotation": T_trk[:, :3, :3],
        },
        "truth": {
            "time_s": s["truth"]["time"],
            "travel_mm": s["truth"]["travel"] * mm,
            "unloading": s["truth"]["unloading"],
            "tension_N": s["truth"]["tension"],
            "tip_position_mm": T_tru[:, :3, 3] * mm,
            "tip_rotation": T_tru[:, :3, :3],
            "ring_position_mm": s["truth"]["ring_position"] * mm,
            "base_force_N": s["truth"]["base_wrench"][:, :3],
            "base_moment_Nmm": s["truth"]["base_wrench"][:, 3:] * mm,
            "cable_length_change_mm": s["truth"]["cable_length_change"] * mm,
            "status": s["truth"]["status"],
        },
    }
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "ccrobot.twin.session"
        f.attrs["format_version"] = 1
        for k, v in rec.meta.items():
            f.attrs[k] = json.dumps(v) if isinstance(v, dict) else v
        for g, data in groups.items():
            for name, a in data.items():
                f.create_dataset(f"{g}/{name}", data=a)


def test_format1_files_are_converted_to_si(quick_session, tmp_path):
    path = tmp_path / "v1.h5"
    _write_format1(quick_session, path)
    s = load_session(path)
    assert s.meta["converted_from"].startswith("ccrobot.twin.session format 1")
    for g, data in _streams(quick_session).items():
        for name, arr in data.items():
            if g == "truth" and name in OPTIONAL["truth"]:  # the contact truth: newer than v1
                assert name not in s[g].data
                continue
            # mm -> m and back: a relative rounding of a few ulp
            np.testing.assert_allclose(s[g][name], arr, rtol=1e-15, atol=1e-18, err_msg=name)


def test_format1_bad_shape_is_refused(quick_session, tmp_path):
    path = tmp_path / "v1.h5"
    _write_format1(quick_session, path)
    with h5py.File(path, "a") as f:
        del f["ft/force_N"]
        f.create_dataset("ft/force_N", shape=(10**12, 3), dtype="f8", chunks=(1024, 3))
    with pytest.raises(ValueError, match=r"/ft/force_N has shape \(1000000000000, 3\)"):
        load_session(path)
