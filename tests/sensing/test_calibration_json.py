import json

import numpy as np
import pytest

from ccrobot.sensing.calibration import (
    FORMAT_VERSION,
    calibration_to_dict,
    load_calibration,
    save_calibration,
)
from ccrobot.sensing.drift import apply_calibration
from ccrobot.sensing.inference import estimate_tensions
from ccrobot.sensing.sessions import Session


def test_round_trip_gives_identical_tensions(tmp_path, small_fit, small_sessions):
    cal = small_fit.calibration
    path = save_calibration(cal, tmp_path / "cal.json")
    back = load_calibration(path)
    s = small_sessions[4]
    a = estimate_tensions(cal, s.counts, s.time).tension
    b = estimate_tensions(back, s.counts, s.time).tension
    np.testing.assert_array_equal(a, b)  # float64 survives JSON exactly (repr round trip)
    assert back.sessions == cal.sessions
    assert back.model_kind == cal.model_kind
    np.testing.assert_array_equal(back.tare_reference, cal.tare_reference)


def test_file_is_documented_json_without_pickle(tmp_path, small_fit):
    doc = json.loads(save_calibration(small_fit.calibration, tmp_path / "c.json").read_text())
    assert doc["format_version"] == FORMAT_VERSION
    assert doc["n_channels"] == 8
    assert doc["input"]["units"] == "V" and doc["output"]["units"] == "N"
    assert doc["tension_columns"][0] == "tension_C1_N"
    assert set(doc["sessions"]) == {"train", "validation", "test"}
    assert set(doc["sessions"]["train"]).isdisjoint(doc["sessions"]["test"])
    assert "play_widths_V" in doc["features"] and "input_mean_V" in doc["model"]["brackets"][0]


def _write(tmp_path, doc):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return path


def test_version_mismatch(tmp_path, small_fit):
    doc = calibration_to_dict(small_fit.calibration)
    doc["format_version"] = 2
    with pytest.raises(ValueError, match="format_version 2 is not supported"):
        load_calibration(_write(tmp_path, doc))


def test_channel_count_mismatch_in_file(tmp_path, small_fit):
    doc = calibration_to_dict(small_fit.calibration)
    doc["n_channels"] = 6
    with pytest.raises(ValueError, match="n_brackets 4 != n_channels / 2"):
        load_calibration(_write(tmp_path, doc))


def test_corrupt_weights(tmp_path, small_fit):
    doc = calibration_to_dict(small_fit.calibration)
    doc["model"]["brackets"][2]["layers"][0]["weights"] = [[1.0, 2.0]]
    with pytest.raises(ValueError, match="invalid model weights"):
        load_calibration(_write(tmp_path, doc))
    doc = calibration_to_dict(small_fit.calibration)
    del doc["tare"]["reference_V"]
    with pytest.raises(ValueError, match="missing key 'reference_V'"):
        load_calibration(_write(tmp_path, doc))


def test_not_a_calibration(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_calibration(tmp_path / "x.json")
    with pytest.raises(ValueError, match="not a ccrobot tension calibration"):
        load_calibration(_write(tmp_path, {"format": "other"}))
    with pytest.raises(FileNotFoundError):
        load_calibration(tmp_path / "missing.json")


def test_calibration_for_other_channel_count_is_refused(small_fit, small_sessions):
    s = small_sessions[4]
    four = Session("four", s.time, s.counts[:, :4])
    with pytest.raises(ValueError, match="has 4 gauge channels, the calibration expects 8"):
        apply_calibration(small_fit.calibration, four, "tare")
    with pytest.raises(ValueError, match=r"shape \(n_samples, 8\)"):
        estimate_tensions(small_fit.calibration, four.counts, four.time)


@pytest.mark.parametrize(
    "path, value, match",
    [
        (("layers", 0, "weights"), 1e300, r"weights\[0\] entries must lie in \[-1e\+06, 1e\+06\]"),
        (("layers", 0, "biases"), -1e300, r"biases\[0\] entries must lie in"),
        (("input_mean_V",), 1e300, r"input_mean entries must lie in"),
    ],
)
def test_an_absurd_parameter_is_refused_even_when_re_signed(tmp_path, small_fit, path, value,
                                                             match):  # fmt: skip
    """A calibration whose checksum was recomputed after a weight became 1e300 would write
    tensions of ~1e299 N: refused by its magnitude, naming the entry and the value."""
    from ccrobot.sensing.calibration import checksum_of

    doc = calibration_to_dict(small_fit.calibration)
    node = doc["model"]["brackets"][1]
    for k in path[:-1]:
        node = node[k]
    a = np.array(node[path[-1]], dtype=float)
    a.flat[0] = value
    node[path[-1]] = a.tolist()
    doc["checksum"]["sha256"] = checksum_of(doc)  # re-signed: the checksum alone passes it
    with pytest.raises(ValueError, match=match) as e:
        load_calibration(_write(tmp_path, doc))
    assert f"{value!r}" in str(e.value)
