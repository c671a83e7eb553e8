"""CDR bytes of the message types ccrobot writes most, without the generic serializer.

The live sink sends a few small messages per loop iteration and the export writes hundreds of
thousands; ``rosbags``' generic serializer costs 5-15 us per small message and 35-50 us per
marker, mostly in its per-field dispatch. Here each message's layout (every field at its CDR
alignment) becomes one :class:`struct.Struct`, built once per shape (the lengths of its strings
and sequences) and cached, so a message is one ``pack`` call. The bytes are those of
``rosbags`` (tests/interop/test_cdr.py compares them on random messages of every type here,
empty sequences and multi-byte strings included); :func:`ccrobot.interop.messages.serialize`
uses :data:`ENCODERS` for these types and ``rosbags`` for all others.

Layout rules (OMG CDR, little endian, as ROS 2 writes it): a 4-byte encapsulation header
``00 01 00 00``; then every primitive aligned to its own size, counted from the end of that
header; a string is a uint32 length that counts the terminating NUL, its UTF-8 bytes and the
NUL; a sequence is a uint32 count and its elements, and a sequence of primitives aligns its
first element only when it has one (as ``rosbags`` does).
"""

from __future__ import annotations

import functools
import struct

import numpy as np

__all__ = ["ENCODERS", "encode", "joint_state", "pose_stamped", "wrench_stamped"]


class _Layout:
    """A little-endian struct format whose fields sit at their CDR alignment."""

    def __init__(self):
        self.parts = ["<BBxx"]  # the encapsulation header: CDR_LE, no options
        self.pos = 0  # offset from the end of the encapsulation header

    def align(self, size: int) -> None:
        pad = -self.pos % size
        if pad:
            self.parts.append(f"{pad}x")
            self.pos += pad

    def put(self, code: str, count: int = 1) -> None:
        size = struct.calcsize("<" + code)
        self.align(size)
        self.parts.append(f"{count}{code}")
        self.pos += size * count

    def raw(self, nbytes: int) -> None:
        self.parts.append(f"{nbytes}s")
        self.pos += nbytes

    def string(self, nbytes: int) -> None:
        self.put("I")
        self.raw(nbytes + 1)  # struct pads the bytes with the NUL

    def seq(self, code: str, count: int) -> None:
        self.put("I")
        if count:
            self.put(code, count)

    def byte_seq(self, nbytes: int) -> None:
        self.put("I")
        self.raw(nbytes)

    def header(self, nbytes: int) -> None:
        self.put("i")  # stamp.sec
        self.put("I")  # stamp.nanosec
        self.string(nbytes)

    def compile(self) -> struct.Struct:
        return struct.Struct("".join(self.parts))


def _header_args(h, out: list) -> int:
    """Append a header's values; returns the frame id's length in bytes."""
    out += (h.stamp.sec, h.stamp.nanosec)
    return _string(h.frame_id, out)


def _string(s: str, out: list) -> int:
    """Append a string's length field and bytes; returns its length in bytes."""
    b = s.encode()
    out += (len(b) + 1, b)
    return len(b)


# geometry_msgs/msg/WrenchStamped and PoseStamped: a header and 6 or 7 float64


@functools.lru_cache(maxsize=256)
def _stamped_layout(nbytes: int, ndoubles: int) -> struct.Struct:
    L = _Layout()
    L.header(nbytes)
    L.put("d", ndoubles)
    return L.compile()


def _stamped(sec: int, nsec: int, frame_id: str, ndoubles: int, values) -> bytes:
    """A header and ``ndoubles`` float64 (struct.error when ``values`` holds another count)."""
    fid = frame_id.encode()
    return _stamped_layout(len(fid), ndoubles).pack(0, 1, sec, nsec, len(fid) + 1, fid, *values)


def _wrench_stamped(m) -> bytes:
    h, f, t = m.header, m.wrench.force, m.wrench.torque
    return _stamped(h.stamp.sec, h.stamp.nanosec, h.frame_id, 6, (f.x, f.y, f.z, t.x, t.y, t.z))


def _pose_stamped(m) -> bytes:
    h, p, q = m.header, m.pose.position, m.pose.orientation
    return _stamped(h.stamp.sec, h.stamp.nanosec, h.frame_id, 7,
                    (p.x, p.y, p.z, q.x, q.y, q.z, q.w))  # fmt: skip


# sensor_msgs/msg/JointState


@functools.lru_cache(maxsize=256)
def _joint_state_layout(key: tuple) -> struct.Struct:
    nfid, names, npos, nvel, neff = key
    L = _Layout()
    L.header(nfid)
    L.put("I")
    for n in names:
        L.string(n)
    for count in (npos, nvel, neff):
        L.seq("d", count)
    return L.compile()


def _joint_state(m) -> bytes:
    sec, nsec = m.header.stamp.sec, m.header.stamp.nanosec
    return _joint_state_pack(sec, nsec, m.header.frame_id, tuple(m.name),
                             (m.position, m.velocity, m.effort))  # fmt: skip


@functools.lru_cache(maxsize=64)
def _names_args(names: tuple) -> tuple:
    args: list = [len(names)]
    lens = tuple(_string(n, args) for n in names)
    return tuple(args), lens


def _joint_state_pack(sec: int, nsec: int, frame_id: str, names: tuple, arrays) -> bytes:
    args = [0, 1, sec, nsec]
    nfid = _string(frame_id, args)
    name_args, lens = _names_args(names)
    args += name_args
    counts = []
    for a in arrays:
        a = [] if a is None else _floats(a)
        counts.append(len(a))
        args.append(len(a))
        args += a
    return _joint_state_layout((nfid, lens, *counts)).pack(*args)


def _floats(a) -> list:
    """A float64 array or sequence as a list of Python floats."""
    if type(a) is np.ndarray:
        return a.astype(np.float64, copy=False).ravel().tolist()
    return [float(x) for x in a]


# ccrobot_msgs/msg/Fields: a header and float64[] data


@functools.lru_cache(maxsize=256)
def _fields_layout(nfid: int, count: int) -> struct.Struct:
    L = _Layout()
    L.header(nfid)
    L.seq("d", count)
    return L.compile()


def _fields(m) -> bytes:
    args = [0, 1]
    nfid = _header_args(m.header, args)
    data = _floats(m.data)
    args.append(len(data))
    args += data
    return _fields_layout(nfid, len(data)).pack(*args)


def joint_state(ns: int, frame_id: str, names: tuple, position=None, velocity=None,
                effort=None) -> bytes:  # fmt: skip
    """``sensor_msgs/msg/JointState`` bytes from the stamp [ns], the joint names (a tuple)
    and the float64 arrays (None: empty), without a message object."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _joint_state_pack(sec, nsec, frame_id, names, (position, velocity, effort))


def wrench_stamped(ns: int, frame_id: str, w) -> bytes:
    """``geometry_msgs/msg/WrenchStamped`` bytes from the stamp [ns] and (Fx, Fy, Fz, Mx, My,
    Mz) [N, N m], without a message object."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _stamped(sec, nsec, frame_id, 6, [float(x) for x in w[:6]])


def pose_stamped(ns: int, frame_id: str, p, q) -> bytes:
    """``geometry_msgs/msg/PoseStamped`` bytes from the stamp [ns], a position [m] and a
    quaternion (x, y, z, w), without a message object."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _stamped(sec, nsec, frame_id, 7, [*map(float, p[:3]), *map(float, q[:4])])


# tf2_msgs/msg/TFMessage


@functools.lru_cache(maxsize=256)
def _tf_layout(key: tuple) -> struct.Struct:
    L = _Layout()
    L.put("I")
    for nfid, nchild in key:
        L.header(nfid)
        L.string(nchild)
        L.put("d", 7)
    return L.compile()


def _tf_message(m) -> bytes:
    args = [0, 1, len(m.transforms)]
    key = []
    for ts in m.transforms:
        nfid = _header_args(ts.header, args)
        nchild = _string(ts.child_frame_id, args)
        tr, q = ts.transform.translation, ts.transform.rotation
        args += (tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w)
        key.append((nfid, nchild))
    return _tf_layout(tuple(key)).pack(*args)


# visualization_msgs/msg/MarkerArray (and Marker)


def _marker_layout(L: _Layout, k: tuple) -> None:
    nfid, nns, npts, ncol, ntexres, ntexfid, nfmt, ntex, nuv, ntext, nmeshres, nfile, nmesh = k
    L.header(nfid)
    L.string(nns)
    L.put("i", 3)  # id, type, action
    L.put("d", 10)  # pose (7), scale (3)
    L.put("f", 4)  # color
    L.put("i")  # lifetime.sec
    L.put("I")  # lifetime.nanosec
    L.put("?")  # frame_locked
    L.seq("d", 3 * npts)  # points: each 3 float64 (a Point is aligned as its first float64)
    L.seq("f", 4 * ncol)
    L.string(ntexres)
    L.header(ntexfid)
    L.string(nfmt)
    L.byte_seq(ntex)
    L.seq("f", 2 * nuv)
    L.string(ntext)
    L.string(nmeshres)
    L.string(nfile)
    L.byte_seq(nmesh)
    L.put("?")


@functools.lru_cache(maxsize=1024)
def _marker_array_layout(key: tuple) -> struct.Struct:
    L = _Layout()
    L.put("I")
    for k in key:
        _marker_layout(L, k)
    return L.compile()


def _marker_args(m, args: list) -> tuple:
    nfid = _header_args(m.header, args)
    nns = _string(m.ns, args)
    p, q, s, c = m.pose.position, m.pose.orientation, m.scale, m.color
    args += (m.id, m.type, m.action, p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z,
             c.r, c.g, c.b, c.a, m.lifetime.sec, m.lifetime.nanosec, m.frame_locked)  # fmt: skip
    args.append(len(m.points))
    for pt in m.points:
        args += (pt.x, pt.y, pt.z)
    args.append(len(m.colors))
    for col in m.colors:
        args += (col.r, col.g, col.b, col.a)
    ntexres = _string(m.texture_resource, args)
    tex = m.texture
    ntexfid = _header_args(tex.header, args)
    nfmt = _string(tex.format, args)
    texdata = bytes(memoryview(tex.data).cast("B"))
    args += (len(texdata), texdata)
    args.append(len(m.uv_coordinates))
    for uv in m.uv_coordinates:
        args += (uv.u, uv.v)
    ntext = _string(m.text, args)
    nmeshres = _string(m.mesh_resource, args)
    nfile = _string(m.mesh_file.filename, args)
    meshdata = bytes(memoryview(m.mesh_file.data).cast("B"))
    args += (len(meshdata), meshdata, m.mesh_use_embedded_materials)
    return (nfid, nns, len(m.points), len(m.colors), ntexres, ntexfid, nfmt, len(texdata),
            len(m.uv_coordinates), ntext, nmeshres, nfile, len(meshdata))  # fmt: skip


def _marker_array(m) -> bytes:
    args = [0, 1, len(m.markers)]
    key = tuple(_marker_args(mk, args) for mk in m.markers)
    return _marker_array_layout(key).pack(*args)


#: The encoders by ROS 2 type name: ``encoder(message) -> bytes`` (with the encapsulation header).
ENCODERS = {
    "geometry_msgs/msg/WrenchStamped": _wrench_stamped,
    "geometry_msgs/msg/PoseStamped": _pose_stamped,
    "sensor_msgs/msg/JointState": _joint_state,
    "tf2_msgs/msg/TFMessage": _tf_message,
    "visualization_msgs/msg/MarkerArray": _marker_array,
    "ccrobot_msgs/msg/Fields": _fields,  # ccrobot.interop.messages.FIELDS_TYPE
}


def encode(msg, typename: str) -> bytes:
    """CDR bytes of ``msg``, a message of one of the types of :data:`ENCODERS`.

    Raises
    ------
    KeyError
        ``typename`` has no encoder here.
    struct.error
        A value does not fit its field (an integer out of range, a non-number).
    """
    return ENCODERS[typename](msg)
