"""Interrupted or tampered files do not load: session completion marks (CSV trailer, HDF5
attributes written last), calibration checksum, size cap, unknown keys; sensing plausibility
(sample rate, tension ranges) and boolean flags."""

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import replace

import h5py
import numpy as np
import pytest

from ccrobot.sensing.calibration import (
    MAX_CALIBRATION_BYTES,
    calibration_to_dict,
    checksum_of,
    load_calibration,
    save_calibration,
)
from ccrobot.sensing.drift import apply_calibration
from ccrobot.sensing.sessions import Session, load_session, load_sessions, write_session


@pytest.fixture(scope="module")
def short(small_sessions):
    s = small_sessions[0]
    n = 400
    return Session(session_id="short", time=s.time[:n], counts=s.counts[:n],
                   status=s.status[:n], tension_ref=s.tension_ref[:n],
                   known_state=s.known_state[:n])  # fmt: skip


def test_csv_has_a_trailer_with_the_row_count(tmp_path, short):
    p = write_session(short, tmp_path / "s.csv")
    assert p.read_text().splitlines()[-1] == "# end: 400 rows"
    assert load_session(p).n_samples == 400


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.999])
def test_csv_cut_mid_write_does_not_load(tmp_path, short, keep):
    p = write_session(short, tmp_path / "s.csv")
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * keep)])  # what a killed non-atomic writer leaves
    with pytest.raises(ValueError, match=r"s\.csv: no completion mark.*interrupted"):
        load_session(p)


def test_csv_rows_removed_do_not_load(tmp_path, short):
    p = write_session(short, tmp_path / "s.csv")
    lines = p.read_text().splitlines()
    del lines[10:20]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="390 data rows but the completion mark says 400"):
        load_session(p)


def test_hdf5_without_completion_mark_does_not_load(tmp_path, short):
    p = write_session(short, tmp_path / "s.h5")
    with h5py.File(p, "r") as f:
        assert f.attrs["complete"] and json.loads(f.attrs["n_samples"])["gauges"] == 400
    with h5py.File(p, "a") as f:
        del f.attrs["complete"]
    with pytest.raises(ValueError, match=r"s\.h5'.*no completion mark"):
        load_session(p)
    p = write_session(short, tmp_path / "t.h5")
    with h5py.File(p, "a") as f:
        f.attrs["n_samples"] = json.dumps({"gauges": 399, "reference": 400})
    with pytest.raises(ValueError, match="400 samples but the completion mark n_samples says 399"):
        load_session(p)


def test_hdf5_cut_does_not_load(tmp_path, short):
    p = write_session(short, tmp_path / "s.h5")
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"s\.h5"):
        load_session(p)


@pytest.mark.parametrize("suffix", [".csv", ".h5"])
def test_session_writer_killed_mid_write(tmp_path, short, suffix):
    """A subprocess killed while writing: the previous file is intact, the folder loads."""
    target = tmp_path / f"short{suffix}"
    write_session(short, target)
    before = target.read_bytes()
    pkl = tmp_path / "s.npz"
    np.savez(pkl, time=short.time, counts=short.counts)
    code = textwrap.dedent(f"""
        import os, signal
        import numpy as np
        import ccrobot.files as files
        from ccrobot.sensing.sessions import Session, write_session
        d = np.load({str(pkl)!r})
        s = Session("short", d["time"], d["counts"] + 1)
        real = os.fsync
        def killed(fd):  # the data is in the temporary file, not yet renamed
            os.kill(os.getpid(), signal.SIGKILL)
        files.os.fsync = killed
        write_session(s, {str(target)!r})
    """)
    r = subprocess.run([sys.executable, "-c", code], env=dict(os.environ), timeout=120)
    assert r.returncode == -9
    assert target.read_bytes() == before
    leftovers = [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]
    assert leftovers, "the child was killed with its temporary file in place"
    assert [s.session_id for s in load_sessions([tmp_path])] == ["short"]  # .tmp ignored


def _doc(small_fit):
    return calibration_to_dict(small_fit.calibration)


def _write(tmp_path, doc, fix_checksum=False):
    if fix_checksum:
        doc["checksum"]["sha256"] = checksum_of(doc)
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(doc))
    return p


def test_tampered_weight_fails_the_checksum(tmp_path, small_fit):
    doc = _doc(small_fit)
    w = doc["model"]["brackets"][1]["layers"][0]["weights"]
    w[0][0] += 1e-9
    with pytest.raises(ValueError, match=r"cal\.json: checksum mismatch.*changed after fitting"):
        load_calibration(_write(tmp_path, doc))
    doc = _doc(small_fit)
    doc["tare"]["known_state_tension_N"][0] += 0.1
    with pytest.raises(ValueError, match="checksum mismatch"):
        load_calibration(_write(tmp_path, doc))
    doc = _doc(small_fit)
    del doc["checksum"]
    with pytest.raises(ValueError, match="no checksum"):
        load_calibration(_write(tmp_path, doc))
    doc = _doc(small_fit)
    doc["provenance"] = {"note": "annotations outside the checksum are allowed"}
    load_calibration(_write(tmp_path, doc))


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d.__setitem__("sample_rate_hz", 1.0), r"unknown key\(s\) \['sample_rate_hz'\]"),
        (lambda d: d["model"].__setitem__("dropout", 0.1), r"model: unknown key\(s\) \['dropout'\]"),
        (lambda d: d["tare"].__setitem__("extra", 1), r"tare: unknown key\(s\) \['extra'\]"),
        (lambda d: d["model"]["brackets"][0].__setitem__("bias", 1),
         r"model.brackets\[0\]: unknown key"),
        (lambda d: d["model"].__setitem__("hidden_layer_sizes", [99]), "hidden_layer_sizes"),
        (lambda d: d["features"].__setitem__("names", ["x"]), "features.names do not match"),
        (lambda d: d.__setitem__("tension_columns", ["a"]), "tension_columns do not match"),
        (lambda d: d["model"]["brackets"][2].__setitem__("output_scale_N", [1e6, 1.0]),
         r"output_scale_N must lie in \(0, 1000\] N; first at index \(2, 0\): 1000000.0 \(1 of 8"),
        (lambda d: d["model"]["brackets"][0].__setitem__("output_scale_N", [0.0, 1.0]),
         "output_scale must be > 0"),
        (lambda d: d["tare"].__setitem__("known_state_tension_N", [-1.0] + [0.3] * 7),
         r"known_state_tension must lie in \[0, 1000\] N.*first at index 0: -1.0"),
    ],
)
def test_unknown_unused_or_implausible_fields(tmp_path, small_fit, edit, match):
    doc = _doc(small_fit)
    edit(doc)
    with pytest.raises(ValueError, match=match):
        load_calibration(_write(tmp_path, doc, fix_checksum=True))


def test_calibration_size_cap_and_not_a_file(tmp_path, small_fit):
    p = save_calibration(small_fit.calibration, tmp_path / "cal.json")
    assert p.stat().st_size < MAX_CALIBRATION_BYTES / 10
    with p.open("a") as f:
        f.truncate(MAX_CALIBRATION_BYTES + 1)
    with pytest.raises(ValueError, match="must be at most"):
        load_calibration(p)
    with pytest.raises(ValueError, match="not a regular file"):
        load_calibration("/dev/zero")
    with pytest.raises(ValueError, match="is a folder"):
        load_calibration(tmp_path)


def test_sample_rate_checked_against_the_calibration(small_fit, short):
    cal = small_fit.calibration
    apply_calibration(cal, short, "none")
    ms = replace(short, time=short.time * 1000.0)  # times in ms read as s
    with pytest.raises(ValueError, match=r"sample rate 0.2 Hz differs .* 200 Hz.*milliseconds"):
        apply_calibration(cal, ms, "none")
    with pytest.raises(ValueError, match=r"tension_known\[2\] = -1.0: must be finite, in \[0"):
        apply_calibration(cal, short, "tare", tension_known=[0.3, 0.3, -1.0] + [0.3] * 5)


def test_reference_tension_range(short):
    ref = np.array(short.tension_ref)
    ref[7, 3] = -5.0  # a sign slip
    ref[9, 3] = -6.0
    with pytest.raises(ValueError, match=r"channel 4 is -5.0 N at sample 7.*\(2 such values\)"):
        replace(short, tension_ref=ref)
    ref[7, 3] = ref[9, 3] = -0.1  # reference sensor noise around zero is fine
    replace(short, tension_ref=ref)


def test_flags_must_be_booleans(tmp_path, short):
    p = write_session(short, tmp_path / "s.csv")
    with pytest.raises(TypeError, match=r"require_reference = 'False'"):
        load_session(p, require_reference="False")
    assert load_session(p, require_reference=np.bool_(True)).tension_ref is not None
