"""Session files: round trips and every kind of bad input named in the issue."""

import h5py
import numpy as np
import pytest

from ccrobot.sensing.el3164 import (
    FLAG_ERROR,
    FLAG_NAN,
    FLAG_SATURATED,
    STATUS_ERROR,
)
from ccrobot.sensing.sessions import (
    Session,
    columns_from_session,
    find_session_files,
    load_session,
    load_sessions,
    session_from_columns,
    write_session,
)


@pytest.fixture(scope="module")
def short(small_sessions):
    s = small_sessions[0]
    n = 400
    return Session(
        session_id="short",
        time=s.time[:n],
        counts=s.counts[:n],
        status=s.status[:n],
        tension_ref=s.tension_ref[:n],
        known_state=s.known_state[:n],
        tension_true=s.tension_true[:n],
    )


def _write_csv(path, cols):
    names = list(cols)
    data = np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.6g",
               footer=f"# end: {data.shape[0]} rows")  # the completion mark


@pytest.mark.parametrize("suffix", [".csv", ".h5"])
def test_round_trip(tmp_path, short, suffix):
    path = write_session(short, tmp_path / f"s{suffix}")
    back = load_session(path, require_reference=True)
    assert back.session_id == "short"
    np.testing.assert_array_equal(back.counts, short.counts)
    np.testing.assert_array_equal(back.status, short.status)
    np.testing.assert_array_equal(back.known_state, short.known_state)
    np.testing.assert_allclose(back.time, short.time, atol=1e-6)  # s, CSV keeps 6 decimals
    np.testing.assert_allclose(back.tension_ref, short.tension_ref, atol=1e-5)  # N


def test_minimal_real_recording_loads_like_a_simulated_one(tmp_path, short):
    # A rig export with only the required columns, no status, no known_state.
    cols = columns_from_session(short)
    keep = ["time_s", *[f"gauge{i}_counts" for i in range(1, 9)]]
    keep += [f"tension_ref_C{c}_N" for c in range(1, 9)]
    _write_csv(tmp_path / "rig.csv", {k: cols[k] for k in keep})
    s = load_session(tmp_path / "rig.csv", require_reference=True)
    assert s.status is None and s.known_state is None and s.session_id == "rig"
    np.testing.assert_array_equal(s.counts, short.counts)


def test_two_channel_rig(tmp_path, short):
    cols = columns_from_session(short)
    keep = ["time_s", "gauge1_counts", "gauge2_counts", "tension_ref_C1_N", "tension_ref_C5_N"]
    _write_csv(tmp_path / "one.csv", {k: cols[k] for k in keep})
    s = load_session(tmp_path / "one.csv", require_reference=True)
    assert s.layout.n_brackets == 1 and s.layout.cables == (1, 5)


def test_missing_column(tmp_path, short):
    cols = columns_from_session(short)
    del cols["gauge3_counts"]
    _write_csv(tmp_path / "m.csv", cols)
    with pytest.raises(
        ValueError, match=r"m.csv: missing required column\(s\) \['gauge3_counts'\]"
    ):
        load_session(tmp_path / "m.csv")


def test_missing_reference_when_fitting(tmp_path, short):
    cols = {k: v for k, v in columns_from_session(short).items() if "tension_ref" not in k}
    _write_csv(tmp_path / "r.csv", cols)
    assert load_session(tmp_path / "r.csv").tension_ref is None
    with pytest.raises(ValueError, match="tension_ref_C1_N"):
        load_session(tmp_path / "r.csv", require_reference=True)


def test_misnamed_column_gets_a_suggestion(tmp_path, short):
    cols = columns_from_session(short)
    cols["tension_ref_C1_n"] = cols.pop("tension_ref_C1_N")
    _write_csv(tmp_path / "x.csv", cols)
    with pytest.raises(
        ValueError, match=r"'tension_ref_C1_n' \(did you mean 'tension_ref_C1_N'\?\)"
    ):
        load_session(tmp_path / "x.csv")
    cols = columns_from_session(short)
    cols["time_ms"] = cols.pop("time_s")
    _write_csv(tmp_path / "t.csv", cols)
    with pytest.raises(ValueError, match="missing required column 'time_s'"):
        load_session(tmp_path / "t.csv")


def test_nan_rows_are_flagged_not_dropped(tmp_path, short):
    cols = columns_from_session(short)
    cols["gauge2_counts"] = cols["gauge2_counts"].astype(float)
    cols["gauge2_counts"][10] = np.nan
    _write_csv(tmp_path / "n.csv", cols)
    text = (tmp_path / "n.csv").read_text().replace("nan", "", 1)  # an empty field
    (tmp_path / "n.csv").write_text(text)
    s = load_session(tmp_path / "n.csv")
    assert s.n_samples == short.n_samples
    assert s.flags()[10, 1] == FLAG_NAN
    assert s.summary()["flagged_nan"] == 1


def test_nan_time_is_an_error(short):
    cols = columns_from_session(short)
    cols["time_s"] = cols["time_s"].copy()
    cols["time_s"][5] = np.nan
    with pytest.raises(ValueError, match=r"time_s is not finite at sample 5"):
        session_from_columns(cols, "s")


def test_non_monotonic_time(short):
    cols = columns_from_session(short)
    t = cols["time_s"].copy()
    t[100] = t[98]
    cols["time_s"] = t
    with pytest.raises(ValueError, match=r"strictly increasing; sample 100 is"):
        session_from_columns(cols, "s", source="f.csv")


def test_saturated_and_status_bits_are_flagged(short):
    cols = columns_from_session(short)
    cols["gauge4_counts"] = cols["gauge4_counts"].copy()
    cols["gauge4_counts"][7] = 0x7FFF
    cols["gauge1_status"] = cols["gauge1_status"].copy()
    cols["gauge1_status"][8] |= STATUS_ERROR
    s = session_from_columns(cols, "s")
    f = s.flags()
    assert f[7, 3] == FLAG_SATURATED and f[8, 0] == FLAG_ERROR
    assert s.summary()["flagged_samples"] == 2


@pytest.mark.parametrize(
    ("column", "value", "match"),
    [
        ("gauge1_counts", 40000.0, r"gauge1_counts must be an INT16 process value .* 40000"),
        ("gauge1_counts", 12.5, r"gauge1_counts must be an INT16"),
        ("gauge2_status", -1.0, r"gauge2_status must be an integer in 0..65535"),
        ("known_state", 2.0, r"known_state' must be 0 or 1, got 2.0 at sample 3"),
    ],
)
def test_out_of_range_values(short, column, value, match):
    cols = columns_from_session(short)
    cols[column] = cols[column].astype(float)
    cols[column][3] = value
    with pytest.raises(ValueError, match=match):
        session_from_columns(cols, "s")


def test_wrong_channel_count(short):
    cols = {k: v for k, v in columns_from_session(short).items() if k.startswith(("time", "gauge"))}
    for i in (6, 7, 8):
        cols.pop(f"gauge{i}_counts", None)
        cols.pop(f"gauge{i}_status", None)
    with pytest.raises(ValueError, match="gauge5_counts"):
        session_from_columns(cols, "s")


def test_empty_and_duplicate_and_missing_files(tmp_path):
    (tmp_path / "e.csv").write_text("time_s,gauge1_counts,gauge2_counts\n")
    with pytest.raises(ValueError, match="no data rows"):
        load_session(tmp_path / "e.csv")
    (tmp_path / "d.csv").write_text("time_s,time_s\n0,1\n")
    with pytest.raises(ValueError, match="duplicate column"):
        load_session(tmp_path / "d.csv")
    with pytest.raises(FileNotFoundError, match="session file not found"):
        load_session(tmp_path / "nope.csv")
    with pytest.raises(ValueError, match=r"must end in \.csv"):
        (tmp_path / "a.txt").write_text("x")
        load_session(tmp_path / "a.txt")


def test_hdf5_version_check(tmp_path, short):
    path = write_session(short, tmp_path / "v.h5")
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(ValueError, match="format_version 99 is not supported"):
        load_session(path)


def test_folders_and_unique_ids(tmp_path, short):
    write_session(short, tmp_path / "a.csv")
    write_session(short, tmp_path / "b.h5")
    assert [p.name for p in find_session_files([tmp_path])] == ["a.csv", "b.h5"]
    with pytest.raises(ValueError, match=r"duplicate session id\(s\) \['short'\]"):
        load_sessions([tmp_path])


def test_session_never_aliases_caller_arrays(short):
    counts = np.array(short.counts)
    s = Session("x", short.time, counts)
    counts[0, 0] = -1
    assert s.counts[0, 0] != -1
    assert not s.counts.flags.writeable


def test_hdf5_is_the_common_recording_format(tmp_path, short):
    from ccrobot.frames import read_recording
    from ccrobot.sensing.sessions import session_from_recording

    path = write_session(short, tmp_path / "r.h5")
    rec = read_recording(path, kind="calibration_session")
    assert set(rec.streams) == {"gauges", "reference", "truth"}
    assert rec.meta["session_id"] == "short"
    np.testing.assert_array_equal(rec["gauges"]["counts"], short.counts)
    np.testing.assert_array_equal(rec["reference"]["tension"], short.tension_ref)
    assert rec["gauges"]["status"].dtype == np.uint16
    back = session_from_recording(rec, source=str(path))
    np.testing.assert_array_equal(back.known_state, short.known_state)
    np.testing.assert_array_equal(back.tension_true, short.tension_true)


def test_format1_hdf5_still_loads(tmp_path, short):
    """The layout written before the common format: one dataset per column at the root."""
    path = tmp_path / "v1.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = 1
        f.attrs["session_id"] = "old"
        for name, values in columns_from_session(short).items():
            f.create_dataset(name, data=values)
    s = load_session(path, require_reference=True)
    assert s.session_id == "old"
    np.testing.assert_array_equal(s.counts, short.counts)
    np.testing.assert_array_equal(s.tension_ref, short.tension_ref)
    with h5py.File(path, "a") as f:
        del f["time_s"]
        f.create_dataset("time_s", shape=(10**12,), dtype="f8", chunks=(4096,))
    with pytest.raises(ValueError, match=r"/time_s has shape \(1000000000000,\)"):
        load_session(path)


def test_hdf5_without_reference_when_fitting(tmp_path, short):
    s = Session("noref", short.time, short.counts, short.status)
    path = write_session(s, tmp_path / "noref.h5")
    assert load_session(path).tension_ref is None
    with pytest.raises(ValueError, match="missing stream /reference"):
        load_session(path, require_reference=True)
