"""ROS 2 messages from ccrobot's SI arrays, and back: stamps, poses, wrenches, joint states,
transforms and markers (the message types of ROS 2 Humble, serialized as CDR by ``rosbags``).

One small function per message: ``wrench_stamped(stamp_ns, frame_id, wrench)`` returns the
message object, :func:`serialize` turns it into CDR bytes, and :func:`schema_text` gives the
``ros2msg`` schema that MCAP files and the Foxglove server carry beside the bytes. The export
(:mod:`ccrobot.interop.mcap_export`) and the live sink (:mod:`ccrobot.interop.foxglove_sink`)
build the same messages with these functions.

Times: a stream time ``t`` [s] becomes the integer nanoseconds ``round(t * 1e9)``
(:func:`ns_from_seconds`); ``builtin_interfaces/Time`` holds it as ``sec`` + ``nanosec``.

Rotations: ``geometry_msgs/Quaternion`` (x, y, z, w) from a rotation matrix by Shepperd's
method (:func:`quaternion_from_rotation`), batch-native over leading axes; w >= 0.

>>> import numpy as np
>>> q = quaternion_from_rotation(np.eye(3))
>>> q.tolist()
[0.0, 0.0, 0.0, 1.0]
>>> bool(np.allclose(rotation_from_quaternion(q), np.eye(3)))
True
>>> ns_from_seconds(np.array([0.0, 1.5e-3, 34.000000001])).tolist()
[0, 1500000, 34000000001]
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ccrobot.interop.cdr import ENCODERS
from ccrobot.interop.extra import require

__all__ = [
    "CUSTOM_TYPES",
    "FIELDS_TYPE",
    "ns_from_seconds",
    "quaternion_from_rotation",
    "rotation_from_quaternion",
    "schema_text",
    "seconds_from_ns",
    "serialize",
    "typestore",
]

#: The message definitions are those of ROS 2 Humble (rosbags' store of that release).
STORE = "ROS2_HUMBLE"
#: A ccrobot message for the datasets of a stream that no standard type carries: the values
#: of the stream's remaining datasets at one sample, flattened in the order the MCAP channel's
#: metadata names (``fields``: ``name:dtype:shape;...``), as float64 (integers up to 2**53 and
#: booleans exactly).
FIELDS_TYPE = "ccrobot_msgs/msg/Fields"
CUSTOM_TYPES = {FIELDS_TYPE: "std_msgs/Header header\nfloat64[] data\n"}


@functools.cache
def typestore():
    """The rosbags type store: ROS 2 Humble's messages plus :data:`CUSTOM_TYPES`."""
    (typesys,) = require("rosbags.typesys")
    ts = typesys.get_typestore(getattr(typesys.Stores, STORE))
    types = {}
    for name, text in CUSTOM_TYPES.items():
        types.update(typesys.get_types_from_msg(text, name))
    ts.register(types)
    return ts


@functools.cache
def schema_text(typename: str) -> str:
    """The ``ros2msg`` schema of ``typename`` (the definition and those it uses)."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def serialize(msg, typename: str) -> bytes:
    """CDR bytes of ``msg`` (little endian, as ROS 2 writes them): by the one-``pack``
    encoders of :mod:`ccrobot.interop.cdr` for the types it covers (the same bytes), by
    ``rosbags`` for every other type."""
    enc = ENCODERS.get(typename)
    if enc is not None:
        return enc(msg)
    return bytes(typestore().serialize_cdr(msg, typename))


def ns_from_seconds(t) -> np.ndarray:
    """Integer nanoseconds of times ``t`` [s] (int64, rounded to the nearest ns)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def seconds_from_ns(ns) -> np.ndarray:
    """Times [s] from integer nanoseconds (float64, within 1 ns of the original times)."""
    return np.asarray(ns, dtype=np.int64) / 1e9


def quaternion_from_rotation(R) -> np.ndarray:
    """Unit quaternions (..., 4) as (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3).

    Shepperd's method: the largest of 1 + trace, 1 + 2 R_ii - trace picks the stable formula.
    """
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    cand = np.stack([m00 + m11 + m22, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    # w largest
    s = np.sqrt(np.maximum(1.0 + m00 + m11 + m22, 0.0)) * 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        qw = np.stack([(R[..., 2, 1] - R[..., 1, 2]) / s, (R[..., 0, 2] - R[..., 2, 0]) / s,
                       (R[..., 1, 0] - R[..., 0, 1]) / s, 0.25 * s], axis=-1)  # fmt: skip
        s = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2.0
        qx = np.stack([0.25 * s, (R[..., 0, 1] + R[..., 1, 0]) / s,
                       (R[..., 0, 2] + R[..., 2, 0]) / s, (R[..., 2, 1] - R[..., 1, 2]) / s],
                      axis=-1)  # fmt: skip
        s = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 0.0)) * 2.0
        qy = np.stack([(R[..., 0, 1] + R[..., 1, 0]) / s, 0.25 * s,
                       (R[..., 1, 2] + R[..., 2, 1]) / s, (R[..., 0, 2] - R[..., 2, 0]) / s],
                      axis=-1)  # fmt: skip
        s = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 0.0)) * 2.0
        qz = np.stack([(R[..., 0, 2] + R[..., 2, 0]) / s, (R[..., 1, 2] + R[..., 2, 1]) / s,
                       0.25 * s, (R[..., 1, 0] - R[..., 0, 1]) / s], axis=-1)  # fmt: skip
    for i, cand_q in enumerate((qw, qx, qy, qz)):
        sel = k == i
        q[sel] = cand_q[sel]
    q *= np.where(q[..., 3:] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotation_from_quaternion(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) as (x, y, z, w) (normalized)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


class Builders:
    """Message constructors bound to the type store (attribute look-ups done once)."""

    def __init__(self):
        T = typestore().types
        self.Time = T["builtin_interfaces/msg/Time"]
        self.Duration = T["builtin_interfaces/msg/Duration"]
        self.Header = T["std_msgs/msg/Header"]
        self.Vector3 = T["geometry_msgs/msg/Vector3"]
        self.Point = T["geometry_msgs/msg/Point"]
        self.Quaternion = T["geometry_msgs/msg/Quaternion"]
        self.Pose = T["geometry_msgs/msg/Pose"]
        self.Wrench = T["geometry_msgs/msg/Wrench"]
        self.WrenchStamped = T["geometry_msgs/msg/WrenchStamped"]
        self.PoseStamped = T["geometry_msgs/msg/PoseStamped"]
        self.Transform = T["geometry_msgs/msg/Transform"]
        self.TransformStamped = T["geometry_msgs/msg/TransformStamped"]
        self.TFMessage = T["tf2_msgs/msg/TFMessage"]
        self.JointState = T["sensor_msgs/msg/JointState"]
        self.ColorRGBA = T["std_msgs/msg/ColorRGBA"]
        self.Marker = T["visualization_msgs/msg/Marker"]
        self.MarkerArray = T["visualization_msgs/msg/MarkerArray"]
        self.CompressedImage = T["sensor_msgs/msg/CompressedImage"]
        self.MeshFile = T["visualization_msgs/msg/MeshFile"]
        self.Fields = T[FIELDS_TYPE]
        self.empty = np.zeros(0)
        self.empty_u8 = np.zeros(0, np.uint8)

    def header(self, ns: int, frame_id: str):
        sec, nsec = divmod(int(ns), 1_000_000_000)
        return self.Header(self.Time(sec, nsec), frame_id)

    def wrench_stamped(self, ns: int, frame_id: str, w) -> object:
        """``geometry_msgs/msg/WrenchStamped`` from (Fx, Fy, Fz, Mx, My, Mz) [N, N m]."""
        V = self.Vector3
        return self.WrenchStamped(
            self.header(ns, frame_id),
            self.Wrench(V(float(w[0]), float(w[1]), float(w[2])),
                        V(float(w[3]), float(w[4]), float(w[5]))),
        )  # fmt: skip

    def pose(self, p, q) -> object:
        return self.Pose(
            self.Point(float(p[0]), float(p[1]), float(p[2])),
            self.Quaternion(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        )

    def pose_stamped(self, ns: int, frame_id: str, p, q) -> object:
        """``geometry_msgs/msg/PoseStamped`` from a position [m] and a quaternion (x, y, z, w)."""
        return self.PoseStamped(self.header(ns, frame_id), self.pose(p, q))

    def joint_state(self, ns: int, names, position=None, effort=None) -> object:
        """``sensor_msgs/msg/JointState``: ``position`` [rad] and/or ``effort`` [N]."""
        pos = self.empty if position is None else np.asarray(position, dtype=np.float64)
        eff = self.empty if effort is None else np.asarray(effort, dtype=np.float64)
        return self.JointState(self.header(ns, ""), list(names), pos, self.empty, eff)

    def tf_message(self, ns: int, parent: str, children, translations) -> object:
        """``tf2_msgs/msg/TFMessage``: frames ``children`` at ``translations`` (k, 3) [m] in
        ``parent``, axes parallel to it."""
        V, Q = self.Vector3, self.Quaternion
        h = self.header(ns, parent)
        return self.TFMessage(
            [
                self.TransformStamped(
                    h, c, self.Transform(V(*map(float, p)), Q(0.0, 0.0, 0.0, 1.0))
                )
                for c, p in zip(children, translations, strict=True)
            ]
        )

    def fields(self, ns: int, values) -> object:
        return self.Fields(self.header(ns, ""), np.asarray(values, dtype=np.float64))

    def marker(self, ns: int, frame_id: str, namespace: str, ident: int, kind: int,
               points, scale, rgba) -> object:  # fmt: skip
        """One ``visualization_msgs/msg/Marker`` (ADD) with ``points`` (k, 3) [m]."""
        P = self.Point
        return self.Marker(
            header=self.header(ns, frame_id),
            ns=namespace,
            id=int(ident),
            type=int(kind),
            action=0,
            pose=self.pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            scale=self.Vector3(*map(float, scale)),
            color=self.ColorRGBA(*map(float, rgba)),
            lifetime=self.Duration(0, 0),
            frame_locked=False,
            points=[P(*map(float, p)) for p in points],
            colors=[],
            texture_resource="",
            texture=self.CompressedImage(self.header(0, ""), "", self.empty_u8),
            uv_coordinates=[],
            text="",
            mesh_resource="",
            mesh_file=self.MeshFile("", self.empty_u8),
            mesh_use_embedded_materials=False,
        )

    def delete_marker(self, ns: int, frame_id: str, namespace: str, ident: int) -> object:
        """A DELETE marker (the arrow of a contact that ended)."""
        m = self.marker(ns, frame_id, namespace, ident, 0, (), (0, 0, 0), (0, 0, 0, 0))
        m.action = 2
        return m


MARKER_ARROW, MARKER_LINE_STRIP, MARKER_SPHERE_LIST = 0, 4, 7


def finite(a) -> bool:
    """Every element finite."""
    return bool(np.all(np.isfinite(a)))


def isnan_scalar(x) -> bool:
    return x is None or not math.isfinite(float(x))
