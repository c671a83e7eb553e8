"""Rig files: designer units (ms, mm) in, SI configs out; typos and gaps are errors."""

from __future__ import annotations

import pytest

from ccrobot.runtime.rig import load_rig, rig_from_dict
from ccrobot.runtime.watchdog import WatchdogConfig

RIG = """
name = "bench-1"

[ads]
ams_net_id = "5.80.201.232.1.1"
port = 851
ip_address = "192.168.10.2"
timeout_ms = 25
buffer_length = 128
sample_period_ms = 0.5
travel_unit = "um"

[ads.variables]
sample_counter = "GVL_Host.nSampleCounter"
gauge_counts = "GVL_Host.aGaugeCounts"
gauge_status = "GVL_Host.aGaugeStatus"
encoder_travel = "GVL_Host.aEncoderTravel"
setpoints = "GVL_Host.aSetpoints"
heartbeat = "GVL_Host.nHostHeartbeat"
safe_state = "GVL_Host.bSafeState"

[netft]
host = "192.168.1.1"
counts_per_N = 1000000
counts_per_Nm = 2000000
queue_length = 2048

[watchdog]
stale_after_ms = 20
plc_timeout_ms = 40
max_loss_rate = 0.02
loop_period_ms = 1
max_iteration_ms = 15
"""


def test_a_full_rig_file_is_read_in_si(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(RIG)
    rig = load_rig(path)
    assert rig.name == "bench-1"
    assert rig.ads.ams_net_id == "5.80.201.232.1.1" and rig.ads.ip_address == "192.168.10.2"
    assert rig.ads.timeout_s == pytest.approx(0.025) and rig.ads.sample_period_s == pytest.approx(
        5e-4
    )
    assert rig.ads.buffer_length == 128 and rig.ads.travel_unit == "um"
    assert rig.ads.variables.safe_state == "GVL_Host.bSafeState"
    assert rig.netft.host == "192.168.1.1" and rig.netft.port == 49152
    assert (rig.netft.counts_per_force, rig.netft.counts_per_torque) == (1e6, 2e6)
    w = rig.watchdog
    assert w.stale_after_s == pytest.approx(0.020) and w.plc_timeout_s == pytest.approx(0.040)
    assert w.max_loss_rate == 0.02 and w.max_iteration_s == pytest.approx(0.015)
    assert w.max_gap == WatchdogConfig().max_gap  # defaults where the file is silent


def test_sections_are_optional():
    rig = rig_from_dict({})
    assert rig.ads is None and rig.netft is None and rig.watchdog == WatchdogConfig()


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        (
            {"netft": {"host": "h", "counts_per_n": 1}},
            r"\[netft\]: unknown key\(s\) \['counts_per_n'\]",
        ),
        ({"watchdog": {"stale_after_s": 0.03}}, r"unknown key\(s\) \['stale_after_s'\]"),
        ({"netft": {"counts_per_N": 1}}, "missing key 'host'"),
        ({"ads": {"ams_net_id": "1.2.3.4.1.1"}}, r"missing table \[ads.variables\]"),
        (
            {"ads": {"ams_net_id": "1.2.3.4.1.1", "variables": {"heartbeat": "x"}}},
            r"missing key\(s\) \['encoder_travel'",
        ),
        ({"watchdog": {"stale_after_ms": "30"}}, "stale_after_ms = '30': must be a number"),
        (
            {"watchdog": {"stale_after_ms": 0}},
            "stale_after_s = 0",
        ),  # the dataclass checks the SI value
        ({"backend": "sim"}, r"unknown key\(s\) \['backend'\]"),
    ],
)
def test_bad_rig_files_are_rejected_with_the_key_named(doc, message):
    with pytest.raises(ValueError, match=message):
        rig_from_dict(doc)


def test_robot_and_calibration_keys_are_paths_relative_to_the_rig_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "bench.toml").write_text("x")
    (tmp_path / "cal").mkdir()
    (tmp_path / "cal" / "unit.json").write_text("{}")
    path = tmp_path / "rig.toml"
    path.write_text('robot = "robots/bench.toml"\ncalibration = "cal/unit.json"\n')
    rig = load_rig(path)
    assert rig.robot == str((tmp_path / "robots" / "bench.toml").resolve())
    assert rig.calibration == (tmp_path / "cal" / "unit.json").resolve()
    assert rig.path == path.resolve()
    # relative to the rig file, not to the working directory
    assert load_rig(str(path)).calibration == rig.calibration
    # a preset name is a preset; absent keys are None
    assert rig_from_dict({"robot": "dual"}).robot == "dual"
    assert rig_from_dict({}).robot is None and rig_from_dict({}).calibration is None


@pytest.mark.parametrize(
    ("text", "error", "message"),
    [
        ('calibration = "missing.json"', FileNotFoundError,
         r"rig.toml: calibration = 'missing.json': no such file .*missing.json.* relative to"),
        ('robot = "nobot"', FileNotFoundError, r"robot = 'nobot': no such file .*presets: single"),
        ("calibration = 3", ValueError, r"calibration = 3: must be a file path"),
        ('calibration = ""', ValueError, r"calibration = '': must be a file path"),
        ("robot = 1.5", ValueError, r"robot = 1.5: must be a preset name or a file path"),
        ('calibration = "."', ValueError, r"is not a regular file"),
        ("name = 5", ValueError, r"name = 5: must be a string"),
        ("[watchdog\n", ValueError, r"rig.toml': not valid TOML"),
    ],
)  # fmt: skip
def test_bad_robot_and_calibration_keys_name_the_file_key_and_path(tmp_path, text, error, message):
    path = tmp_path / "rig.toml"
    path.write_text(text + "\n")
    with pytest.raises(error, match=message):
        load_rig(path)


def test_a_missing_rig_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="rig file .*nope.toml.* does not exist"):
        load_rig(tmp_path / "nope.toml")
