"""The one-``pack`` CDR encoders give rosbags' bytes, byte for byte, on random messages of
every type they cover: empty and non-empty sequences (the alignment of an empty float64
sequence), strings of 0-8 characters with multi-byte UTF-8, negative stamps, non-finite
values; the raw-value encoders of the live sink give the same bytes as the message path; and
rosbags reads the bytes back."""

from __future__ import annotations

import math
import random
import struct

import numpy as np
import pytest

pytest.importorskip("rosbags")

from ccrobot.interop import cdr, markers  # noqa: E402
from ccrobot.interop.messages import FIELDS_TYPE, Builders, serialize, typestore  # noqa: E402

N_CASES = 200


def _text(rng: random.Random) -> str:
    return "".join(rng.choice("abz_/09é→") for _ in range(rng.randrange(0, 9)))


def _values(rng: random.Random, n: int) -> np.ndarray:
    v = np.array([rng.uniform(-1e3, 1e3) for _ in range(n)])
    if n and rng.random() < 0.2:
        v[rng.randrange(n)] = rng.choice([math.inf, -math.inf, math.nan, -0.0, 5e-324])
    return v


def _messages(rng: random.Random, b: Builders):
    ns = rng.randrange(-(2**40), 2**40)  # negative stamps: sec < 0, nanosec >= 0
    k = rng.randrange(0, 4)
    joint = b.joint_state(ns, [_text(rng) for _ in range(rng.randrange(0, 5))],
                          position=None if rng.random() < 0.4 else _values(rng, rng.randrange(0, 4)),
                          effort=None if rng.random() < 0.4 else _values(rng, rng.randrange(0, 4)))  # fmt: skip
    joint.velocity = _values(rng, rng.randrange(0, 3))
    marker = b.marker(ns, _text(rng), _text(rng), rng.randrange(-5, 5), rng.choice([0, 4, 7]),
                      _values(rng, 3 * rng.randrange(0, 5)).reshape(-1, 3), _values(rng, 3),
                      np.random.default_rng(rng.randrange(99)).random(4))  # fmt: skip
    marker.colors = [b.ColorRGBA(*map(float, _values(rng, 4))) for _ in range(rng.randrange(0, 3))]
    marker.text, marker.frame_locked = _text(rng), rng.random() < 0.5
    marker.lifetime = b.Duration(rng.randrange(-5, 5), rng.randrange(0, 10**9))
    marker.texture.data = np.frombuffer(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 6))),
                                        np.uint8)  # fmt: skip
    marker.mesh_file.data = np.frombuffer(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 6))),
                                          np.uint8)  # fmt: skip
    uv = typestore().types["visualization_msgs/msg/UVCoordinate"]
    marker.uv_coordinates = [uv(*map(float, _values(rng, 2))) for _ in range(rng.randrange(0, 3))]
    marker.mesh_use_embedded_materials = rng.random() < 0.5
    pts = np.random.default_rng(rng.randrange(99)).random((rng.randrange(2, 30), 3)) * 0.05
    return [
        (b.wrench_stamped(ns, _text(rng), _values(rng, 6)), "geometry_msgs/msg/WrenchStamped"),
        (b.pose_stamped(ns, _text(rng), _values(rng, 3), _values(rng, 4)), "geometry_msgs/msg/PoseStamped"),
        (joint, "sensor_msgs/msg/JointState"),
        (b.tf_message(ns, _text(rng), [_text(rng) for _ in range(k)], _values(rng, 3 * k).reshape(k, 3)),
         "tf2_msgs/msg/TFMessage"),
        (b.MarkerArray([marker] * rng.randrange(0, 3)), "visualization_msgs/msg/MarkerArray"),
        (markers.estimate_markers(b, ns, pts, 0.02, 0.015, 0.025, _values(rng, 3)),
         "visualization_msgs/msg/MarkerArray"),
        (b.fields(ns, _values(rng, rng.randrange(0, 7))), FIELDS_TYPE),
    ]  # fmt: skip


def test_every_encoder_gives_rosbags_bytes_on_random_messages():
    rng, b, ts = random.Random(20261224), Builders(), typestore()
    seen = set()
    for _ in range(N_CASES):
        for msg, typ in _messages(rng, b):
            ours = cdr.encode(msg, typ)
            assert ours == bytes(ts.serialize_cdr(msg, typ)), typ
            assert serialize(msg, typ) == ours
            seen.add(typ)
    assert seen == set(cdr.ENCODERS)  # every encoder was exercised


def test_rosbags_reads_the_bytes_back():
    rng, b, ts = random.Random(7), Builders(), typestore()
    for msg, typ in _messages(rng, b):
        back = ts.deserialize_cdr(cdr.encode(msg, typ), typ)
        assert ts.serialize_cdr(back, typ) == ts.serialize_cdr(msg, typ), typ


def test_the_raw_value_encoders_match_the_message_path():
    rng, b = random.Random(3), Builders()
    for _ in range(N_CASES):
        ns, fid = rng.randrange(-(2**40), 2**40), _text(rng)
        w, p, q = _values(rng, 6), _values(rng, 3), _values(rng, 4)
        assert cdr.wrench_stamped(ns, fid, w) == serialize(b.wrench_stamped(ns, fid, w),
                                                           "geometry_msgs/msg/WrenchStamped")  # fmt: skip
        assert cdr.pose_stamped(ns, fid, p, q) == serialize(b.pose_stamped(ns, fid, p, q),
                                                            "geometry_msgs/msg/PoseStamped")  # fmt: skip
        names = tuple(_text(rng) for _ in range(rng.randrange(0, 9)))
        pos = None if rng.random() < 0.5 else _values(rng, rng.randrange(0, 5))
        eff = None if rng.random() < 0.5 else list(_values(rng, rng.randrange(0, 5)))
        assert cdr.joint_state(ns, "", names, position=pos, effort=eff) == serialize(
            b.joint_state(ns, names, position=pos, effort=eff), "sensor_msgs/msg/JointState"
        )


def test_a_layout_by_hand():
    """WrenchStamped with frame "ft" at 1.5 s: the offsets of the CDR rules, written out."""
    data = cdr.wrench_stamped(1_500_000_000, "ft", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian, no options
    body = data[4:]
    assert struct.unpack_from("<iII", body, 0) == (1, 500_000_000, 3)  # sec, nanosec, len("ft\0")
    assert body[12:15] == b"ft\x00"
    assert body[15] == 0  # padding to the float64 at 16
    assert struct.unpack_from("<6d", body, 16) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert len(body) == 16 + 48


def test_values_that_do_not_fit_raise():
    with pytest.raises(struct.error):
        cdr.wrench_stamped(2**80, "", [0.0] * 6)  # sec beyond int32
    with pytest.raises(KeyError):
        cdr.encode(None, "std_msgs/msg/String")
