"""MCAP export and import: HDF5 -> MCAP -> HDF5 gives every dataset back (1e-12, times to
1 ns), and an independent reader (the ``mcap`` reader with the ``mcap-ros2-support``
decoder; the export serializes with ``rosbags``) sees the standard ROS 2 messages with the
session's values."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ccrobot.cli import EXIT_MISSING_EXTRA, EXIT_OK, EXIT_USAGE, main
from ccrobot.frames import read_recording, write_recording
from ccrobot.interop import export_mcap, recording_from_bag
from ccrobot.interop.messages import ns_from_seconds

TOL = 1e-12  # every exported value [SI units]; times are compared as integer ns


def _independent(path, topics=None):
    """topic -> list of decoded messages, by the mcap reader and the mcap_ros2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in r.iter_decoded_messages(topics=topics):
            out.setdefault(ch.topic, []).append((msg.log_time, dec))
    return out


def _stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


@pytest.fixture(scope="module")
def exported(full_session, tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "out.mcap"
    summary = export_mcap(full_session, path)
    return path, summary


def test_round_trip_hdf5_mcap_hdf5_gives_every_dataset(
    full_session, exported, tmp_path, assert_same_recording
):
    path, summary = exported
    back = recording_from_bag(path)
    write_recording(back, tmp_path / "back.h5")
    back = read_recording(tmp_path / "back.h5")
    assert back.kind == full_session.kind
    assert back.meta == full_session.meta
    n_fields = assert_same_recording(full_session, back, TOL)
    assert n_fields >= 30  # every stream of the probe session and the estimate
    assert summary.counts["/ccrobot/ft/wrench"] == full_session["ft"].time.size


def test_independent_reader_sees_standard_messages(full_session, exported):
    path, _ = exported
    got = _independent(path)
    rec = full_session
    # F/T: WrenchStamped in the sensor frame, stamped with the stream time
    ft = got["/ccrobot/ft/wrench"]
    w = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                   m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in ft])  # fmt: skip
    assert np.max(np.abs(w - rec["ft"]["wrench"])) <= TOL
    assert {m.header.frame_id for _, m in ft} == {"ft_sensor"}
    assert [_stamp(m.header) for _, m in ft] == ns_from_seconds(rec["ft"].time).tolist()
    assert [t for t, _ in ft] == ns_from_seconds(rec["ft"].time).tolist()  # log times
    # tensions as efforts C1..C8, capstan angles as positions (travel / 4 mm)
    js = got["/ccrobot/gauges/tension"]
    assert list(js[0][1].name) == [f"C{k}" for k in range(1, 9)]
    eff = np.array([m.effort for _, m in js])
    assert np.max(np.abs(eff - rec["gauges"]["tension"])) <= TOL
    cap = np.array([m.position for _, m in got["/ccrobot/encoder/capstans"]])
    assert np.max(np.abs(cap * 4e-3 - rec["encoder"]["capstan_travel"])) <= TOL
    # tip poses: the quaternion read back by scipy gives the session's rotation
    for topic, stream in (("/ccrobot/tracker/tip_pose", "tracker"),
                          ("/ccrobot/truth/tip_pose", "truth")):  # fmt: skip
        T = rec[stream]["T_base_tip"]
        ps = [m.pose for _, m in got[topic]]
        p = np.array([[q.position.x, q.position.y, q.position.z] for q in ps])
        quat = np.array([[q.orientation.x, q.orientation.y, q.orientation.z, q.orientation.w]
                         for q in ps])  # fmt: skip
        assert np.max(np.abs(p - T[:, :3, 3])) <= TOL
        assert np.max(np.abs(Rotation.from_quat(quat).as_matrix() - T[:, :3, :3])) <= 1e-12
    # estimated contact force (a wrench in the base frame, torque 0; NaN: no contact)
    ef = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                   for _, m in got["/ccrobot/estimate/contact_force"]])  # fmt: skip
    np.testing.assert_array_equal(np.isnan(ef), np.isnan(rec["estimate"]["force"]))
    # ring frames on /tf: ring_k at the truth's backbone points
    tf = got["/tf"]
    ring = rec["truth"]["ring_position"]
    tr = np.array([[[x.transform.translation.x, x.transform.translation.y,
                     x.transform.translation.z] for x in m.transforms] for _, m in tf])  # fmt: skip
    assert np.max(np.abs(tr - ring)) <= TOL
    assert [x.child_frame_id for x in tf[0][1].transforms] == [
        f"ring_{k}" for k in range(ring.shape[1])
    ]
    # markers: a backbone line strip through the ring points, the true contact arrow
    mk = got["/ccrobot/truth/markers"][0][1].markers
    assert mk[0].ns == "backbone" and mk[0].type == 4 and len(mk[0].points) == ring.shape[1]
    assert "/ccrobot/estimate/markers" in got and "/tf_static" in got
    # the model's cables: eight line strips, each from its base entry (z = 0, at the channel
    # radius) along the truth's backbone, within the tube's radius of it [m]
    cab = got["/ccrobot/model/cables"]
    assert 0 < len(cab) <= 50 * (rec["truth"].time[-1] - rec["truth"].time[0]) + 1
    strips = cab[0][1].markers
    assert [(m.ns, m.id, m.type) for m in strips] == [("cables_model", k, 4) for k in range(8)]
    from ccrobot.robot import load_robot

    robot = load_robot(rec.meta["robot"])
    backbone = ring[np.searchsorted(rec["truth"].time, cab[0][0] * 1e-9, side="right") - 1]
    for m in strips:
        pts = np.array([[p.x, p.y, p.z] for p in m.points])
        assert len(pts) >= 2 and abs(pts[0, 2]) < 1e-9
        assert np.hypot(pts[0, 0], pts[0, 1]) == pytest.approx(
            robot.cables.pitch_radius, abs=1e-6
        )
        dist = np.min(np.linalg.norm(pts[:, None, :] - backbone[None], axis=2), axis=1)
        assert dist.max() < robot.outer_diameter / 2 + 0.5e-3


def test_metadata_and_schemas(full_session, exported):
    from mcap.reader import make_reader

    path, _ = exported
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        summary = r.get_summary()
    assert json.loads(meta["ccrobot"]["meta"]) == full_session.meta
    assert meta["ccrobot"]["kind"] == "twin_session"
    assert meta["ccrobot.units"]["/ccrobot/ft/wrench"] == "N, N m"
    assert meta["ccrobot.units"]["/ccrobot/gauges/tension"] == "N"
    schemas = {s.name for s in summary.schemas.values()}
    assert {"geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/PoseStamped",
            "tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray",
            "sensor_msgs/msg/JointState"} <= schemas  # fmt: skip
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}


def test_cli_export_refuses_overwrite_and_bad_input(session_file, tmp_path, capsys):
    out = tmp_path / "s.mcap"
    assert main(["export", str(session_file), "-o", str(out)]) == EXIT_OK
    assert "wrote" in capsys.readouterr().out
    assert main(["export", str(session_file), "-o", str(out)]) == EXIT_USAGE
    assert "--force" in capsys.readouterr().err
    assert main(["export", str(session_file), "-o", str(out), "--force"]) == EXIT_OK
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mcap"]  # no temporary file left
    assert main(["export", str(session_file), "-o", str(tmp_path / "s.txt")]) == EXIT_USAGE
    assert "must end in .mcap" in capsys.readouterr().err
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["export", str(bad), "-o", str(tmp_path / "b.mcap")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "bad.h5" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "b.mcap").exists()
    assert main(["export", str(tmp_path / "none.h5"), "-o", str(tmp_path / "n.mcap")]) == EXIT_USAGE


def test_cli_import_refuses_a_cut_mcap(exported, tmp_path, capsys):
    path, _ = exported
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert main(["import", str(cut), "-o", str(tmp_path / "x.h5")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "cut.mcap" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.h5").exists()


def test_cli_round_trip_and_missing_extra(session_file, tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.mcap"
    assert main(["export", str(session_file), "-o", str(out)]) == EXIT_OK
    assert main(["import", str(out), "-o", str(tmp_path / "back.h5"), "--for", "estimate"]) == 0
    assert read_recording(tmp_path / "back.h5").kind == "twin_session"
    # without the extra: one line naming it and the install command, exit 4
    monkeypatch.setitem(__import__("sys").modules, "mcap", None)
    capsys.readouterr()
    assert main(["export", str(session_file), "-o", str(tmp_path / "y.mcap")]) == EXIT_MISSING_EXTRA
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'ccrobot[interop]'" in err and "mcap" in err


def test_export_leaves_the_garbage_collector_as_it_found_it(probe_session, tmp_path, monkeypatch):
    """The export pauses the cyclic collector while it builds its messages and restores the
    caller's setting afterwards, also when the export fails on the way."""
    import gc

    from ccrobot.interop import mcap_export

    assert gc.isenabled()
    export_mcap(probe_session, tmp_path / "a.mcap")
    assert gc.isenabled()
    seen = []

    def failing_write(*args):
        seen.append(gc.isenabled())
        raise OSError("disk full")

    monkeypatch.setattr(mcap_export, "_write", failing_write)
    with pytest.raises(OSError, match="disk full"):
        export_mcap(probe_session, tmp_path / "b.mcap")
    monkeypatch.undo()
    assert seen == [False] and gc.isenabled()
    gc.disable()
    try:
        export_mcap(probe_session, tmp_path / "c.mcap")
        assert not gc.isenabled()
    finally:
        gc.enable()
