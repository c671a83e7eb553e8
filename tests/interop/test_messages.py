"""Messages without the simulated bench: quaternions against scipy, and a small synthetic
session (every topic kind) exported and read back by the independent reader (the ``mcap``
reader with the ``mcap-ros2-support`` decoder)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ccrobot.frames import Recording, Stream
from ccrobot.interop import export_mcap, recording_from_bag
from ccrobot.interop.messages import quaternion_from_rotation


@pytest.mark.parametrize("seed", range(3))
def test_quaternion_round_trip_and_against_scipy(seed):
    R = Rotation.random(500, random_state=seed).as_matrix()
    # the four branches of Shepperd's method: near 0, 180 deg about x, y, z as well
    R = np.concatenate(
        [R, Rotation.from_rotvec(np.diag([3.14159] * 3)).as_matrix(), np.eye(3)[None]]
    )
    q = quaternion_from_rotation(R)
    ref = Rotation.from_matrix(R).as_quat()
    ref *= np.where(ref[:, 3:] < 0, -1, 1)
    assert np.max(np.abs(q - ref)) <= 1e-12
    assert np.max(np.abs(Rotation.from_quat(q).as_matrix() - R)) <= 1e-12


def _decoded(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, _, dec in r.iter_decoded_messages():
            out.setdefault(ch.topic, []).append(dec)
    return out


def test_synthetic_session_every_kind(tmp_path):
    rng = np.random.default_rng(2)
    n = 50
    t = np.arange(n) * 1e-3 + 0.25
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=5).as_matrix()
    T[:, :3, 3] = rng.normal(0, 0.02, (n, 3))
    travel = rng.uniform(-3e-3, 3e-3, (n, 4))
    rec = Recording("runtime_log", {
        "ft": Stream(t, {"wrench": rng.normal(size=(n, 6))}),
        "gauges": Stream(t, {"tension": rng.uniform(0, 5, (n, 4)), "known_state": t < 0.26}),
        "encoder": Stream(t, {"capstan_travel": travel}),
        "command": Stream(t, {"capstan_travel": travel * 0.5, "direction": np.sign(travel[:, 0]).astype(np.int8)}),
        "tracker": Stream(t[::5], {"T_base_tip": T[::5]}),
        "truth": Stream(t[::10], {"ring_position": rng.normal(size=(5, 6, 3)), "T_base_tip": T[::10]}),
    }, {"robot": "no-such-robot", "capstan_radius_m": 5e-3})  # fmt: skip
    path = tmp_path / "s.mcap"
    export_mcap(rec, path)
    got = _decoded(path)
    cap = np.array([m.position for m in got["/ccrobot/encoder/capstans"]])
    assert np.max(np.abs(cap * 5e-3 - travel)) <= 1e-12  # angle = travel / radius
    assert list(got["/ccrobot/encoder/capstans"][0].name) == [
        "capstan1",
        "capstan2",
        "capstan3",
        "capstan4",
    ]
    eff = np.array([m.effort for m in got["/ccrobot/gauges/tension"]])
    assert np.max(np.abs(eff - rec["gauges"]["tension"])) <= 1e-12
    q = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                   m.pose.orientation.w] for m in got["/ccrobot/tracker/tip_pose"]])  # fmt: skip
    assert np.max(np.abs(Rotation.from_quat(q).as_matrix() - T[::5, :3, :3])) <= 1e-12
    assert "/tf_static" not in got  # an unknown robot: no sensor frame to place
    back = recording_from_bag(path)
    for name, s in rec.streams.items():
        for k, a in s.data.items():
            b = back[name][k]
            assert b.dtype == a.dtype
            assert np.max(np.abs(b.astype(float) - a.astype(float))) <= 1e-12, (name, k)


def test_negative_times_are_refused(tmp_path):
    rec = Recording("x", {"ft": Stream([-0.5, 0.0], {"wrench": np.zeros((2, 6))})})
    with pytest.raises(ValueError, match="'ft': time starts at -0.5 s"):
        export_mcap(rec, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()


def test_docs_topic_table_is_the_topic_table():
    import re
    from pathlib import Path

    from ccrobot.interop.topics import TOPICS

    doc = (Path(__file__).resolve().parents[2] / "docs" / "interop.md").read_text()
    rows = []
    for line in doc.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if line.startswith("| `/") and len(cells) == 4:
            rows.append((cells[0], cells[1], re.sub(r" \(.*", "", cells[2]).strip("`"), cells[3]))
    assert rows == [(t.name, t.type, t.target, t.frame_id) for t in TOPICS]


def test_documented_export_numbers():
    """docs/interop.md: markers at most 50 per second of session time, arrows 0.05 m/N,
    capstan radius 4 mm by default (the simulated bench's encoder)."""
    from pathlib import Path

    from ccrobot.interop import markers, mcap_export, topics
    from ccrobot.twin.sensors import EncoderSpec

    doc = " ".join(
        (Path(__file__).resolve().parents[2] / "docs" / "interop.md").read_text().split()
    )
    assert mcap_export.MARKER_RATE_HZ == 50 and "at most 50 per second of session time" in doc
    assert markers.ARROW_M_PER_N == 0.05 and "arrows 0.05 m per newton" in doc
    assert topics.CAPSTAN_RADIUS == EncoderSpec().capstan_radius == 4e-3 and "else 4 mm" in doc
