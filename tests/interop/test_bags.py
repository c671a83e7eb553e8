"""Import of a lab's own recordings with a topic map: an MCAP file written by another writer
(``mcap-ros2-support``'s, from dicts) and a rosbag2 folder (``rosbags``, sqlite3 storage)."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.cli import EXIT_OK, EXIT_USAGE, main
from ccrobot.frames import read_recording
from ccrobot.interop import recording_from_bag
from ccrobot.interop.messages import schema_text, typestore

N = 40
T_NS = (np.arange(N) * 1_000_000 + 5_000_000_123).tolist()  # 1 kHz from 5.000000123 s


def _rng():
    return np.random.default_rng(4)


def _stamp(ns):
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


@pytest.fixture(scope="module")
def lab_mcap(tmp_path_factory):
    """/netft/data (wrench), /vicon/tip (pose, every 10th ms), /tensions (8 efforts named in
    a shuffled order) and a topic ccrobot does not map."""
    from mcap_ros2.writer import Writer

    rng = _rng()
    path = tmp_path_factory.mktemp("lab") / "lab.mcap"
    w6 = rng.normal(size=(N, 6))
    ten = rng.uniform(0, 5, (N, 8))
    order = [3, 0, 7, 1, 6, 2, 5, 4]
    with open(path, "wb") as f:
        w = Writer(f)
        sw = w.register_msgdef(
            "geometry_msgs/msg/WrenchStamped", schema_text("geometry_msgs/msg/WrenchStamped")
        )
        sp = w.register_msgdef(
            "geometry_msgs/msg/PoseStamped", schema_text("geometry_msgs/msg/PoseStamped")
        )
        sj = w.register_msgdef(
            "sensor_msgs/msg/JointState", schema_text("sensor_msgs/msg/JointState")
        )
        for k, ns in enumerate(T_NS):
            h = {"stamp": _stamp(ns), "frame_id": "sensor"}
            v = w6[k]
            w.write_message("/netft/data", sw, {"header": h, "wrench": {
                "force": dict(zip("xyz", v[:3], strict=True)),
                "torque": dict(zip("xyz", v[3:], strict=True))}}, log_time=ns, publish_time=ns)  # fmt: skip
            w.write_message("/tensions", sj, {"header": h, "name": [f"C{i + 1}" for i in order],
                            "position": [], "velocity": [], "effort": ten[k, order].tolist()},
                            log_time=ns, publish_time=ns)  # fmt: skip
            w.write_message("/other", sw, {"header": h, "wrench": {
                "force": {"x": 0, "y": 0, "z": 0}, "torque": {"x": 0, "y": 0, "z": 0}}},
                log_time=ns, publish_time=ns)  # fmt: skip
            if k % 10 == 0:
                a = 0.1 * k
                q = {"x": 0.0, "y": 0.0, "z": np.sin(a / 2), "w": np.cos(a / 2)}
                w.write_message("/vicon/tip", sp, {"header": h, "pose": {
                    "position": {"x": 0.01 * k, "y": 0.0, "z": 0.05}, "orientation": q}},
                    log_time=ns, publish_time=ns)  # fmt: skip
        w.finish()
    return path, w6, ten


TOPIC_MAP = """[topics]
"/netft/data" = "ft.wrench"
"/vicon/tip" = "tracker.T_base_tip"
"/tensions" = "gauges.tension"
"""


def test_lab_mcap_with_a_topic_map(lab_mcap, tmp_path):
    path, w6, ten = lab_mcap
    (tmp_path / "map.toml").write_text(TOPIC_MAP)
    out = tmp_path / "lab.h5"
    args = ["import", str(path), "--topic-map", str(tmp_path / "map.toml"), "-o", str(out)]
    assert main([*args, "--for", "estimate"]) == EXIT_OK
    rec = read_recording(out)
    assert rec.kind == "imported_session" and set(rec.streams) == {"ft", "tracker", "gauges"}
    assert np.max(np.abs(rec["ft"]["wrench"] - w6)) <= 1e-12
    assert np.max(np.abs(rec["gauges"]["tension"] - ten)) <= 1e-12  # reordered by joint name
    assert np.array_equal(np.rint(rec["ft"].time * 1e9).astype(np.int64), T_NS)
    T = rec["tracker"]["T_base_tip"]
    assert T.shape == (4, 4, 4)
    a = 0.1 * 30
    np.testing.assert_allclose(T[3, :3, :3], [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0],
                                              [0, 0, 1]], atol=1e-12)  # fmt: skip
    assert T[3, 0, 3] == pytest.approx(0.3, abs=1e-12)


def _import_args(path, tmp_path, map_text):
    (tmp_path / "map.toml").write_text(map_text)
    return ["import", str(path), "--topic-map", str(tmp_path / "map.toml"), "-o",
            str(tmp_path / "x.h5")]  # fmt: skip


@pytest.mark.parametrize(
    "map_text, words",
    [
        (TOPIC_MAP + '"/missing_a" = "ft.wrench"\n"/missing_b" = "tracker.T_base_tip"\n',
         ["missing topics /missing_a, /missing_b"]),
        ('[topics]\n"/netft/data" = "gauges.tension"\n', ["'/netft/data'", "WrenchStamped",
                                                         "gauges.tension needs sensor_msgs/msg/JointState"]),
        ('[topics]\n"/netft/data" = "ft.force"\n', ["unknown targets", "ft.force"]),
        ('[topics]\n"/netft/data" = "truth.base_wrench"\n"/vicon/tip" = "truth.T_base_tip"\n',
         ["'/netft/data' (40 messages)", "'/vicon/tip' (4)", "stamps differ"]),
    ],
)  # fmt: skip
def test_bad_topic_maps_are_named(lab_mcap, tmp_path, capsys, map_text, words):
    path, _, _ = lab_mcap
    args = _import_args(path, tmp_path, map_text)
    assert main(args) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)


def test_needs_names_missing_streams(lab_mcap, tmp_path, capsys):
    path, _, _ = lab_mcap
    args = _import_args(path, tmp_path, TOPIC_MAP)
    assert main([*args, "--for", "identify"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "missing streams command.direction (identify)" in err and "robot (identify)" in err


def test_rosbag2_folder(tmp_path):
    from rosbags.rosbag2 import Writer

    ts = typestore()
    T = ts.types
    bag = tmp_path / "bag"
    rng = _rng()
    travel = rng.uniform(-2e-3, 2e-3, (N, 4))
    with Writer(bag, version=8) as w:
        conn = w.add_connection("/capstans", "sensor_msgs/msg/JointState", typestore=ts)
        for k, ns in enumerate(T_NS):
            h = T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](**_stamp(ns)), "")
            msg = T["sensor_msgs/msg/JointState"](h, ["a", "b", "c", "d"], travel[k] / 0.005,
                                                  np.zeros(0), np.zeros(0))  # fmt: skip
            w.write(conn, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    rec = recording_from_bag(bag, {"/capstans": "encoder.capstan_travel"}, capstan_radius=0.005)
    assert np.max(np.abs(rec["encoder"]["capstan_travel"] - travel)) <= 1e-12
    assert rec["encoder"].time[0] == pytest.approx(5.000000123, abs=1e-9)
