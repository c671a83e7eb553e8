"""MCAP files and rosbag2 folders to a session (:class:`ccrobot.frames.Recording`).

A **topic map** says which topic becomes which dataset: ``{topic: "stream.dataset"}`` with a
target of :data:`ccrobot.interop.topics.TOPIC_BY_TARGET` (the conversion follows the target:
a ``WrenchStamped`` for ``ft.wrench``, a ``PoseStamped`` for ``tracker.T_base_tip``, a
``JointState`` for ``gauges.tension`` (efforts, joints named C1..Cn or in message order) or
``encoder.capstan_travel`` (positions [rad] times the capstan radius), ...). Without a map,
ccrobot's own topics (the export's) are read, with the ``/ccrobot/<stream>/fields`` topics
and the session metadata: an exported session comes back whole. Topics that map to one
stream must share their header stamps (one time base per stream).

Readers: an ``.mcap`` file through the ``mcap`` reader and the ``mcap-ros2-support``
decoder (the schemas in the file); a rosbag2 folder (``metadata.yaml``; sqlite3 or mcap
storage) through ``rosbags``. Times are the header stamps (``sec`` + ``nanosec`` as
integer nanoseconds, then seconds).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ccrobot.frames import Recording, Stream
from ccrobot.interop import topics
from ccrobot.interop.extra import require
from ccrobot.interop.messages import FIELDS_TYPE, rotation_from_quaternion, seconds_from_ns
from ccrobot.interop.topics import TOPIC_BY_TARGET, TOPICS

__all__ = ["IMPORTED_KIND", "default_topic_map", "load_topic_map", "recording_from_bag"]

IMPORTED_KIND = "imported_session"
_RING = re.compile(r"ring_(\d+)$")


def default_topic_map() -> dict[str, str]:
    """ccrobot's own topics: topic -> ``stream.dataset``."""
    return {t.name: t.target for t in TOPICS}


def load_topic_map(path: str | Path) -> dict[str, str]:
    """A topic map TOML file: a table ``[topics]`` of ``"topic" = "stream.dataset"``."""
    import tomllib

    from ccrobot.files import check_regular_file

    path = check_regular_file(path, max_bytes=1 << 20, what="topic map")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"topic map {str(path)!r}: not TOML ({e})") from None
    extra = sorted(set(doc) - {"topics"})
    if extra or not isinstance(doc.get("topics"), dict):
        raise ValueError(f"topic map {str(path)!r}: needs one table [topics] (topic = "
                         f"\"stream.dataset\"){'; unknown keys: ' + ', '.join(extra) if extra else ''}")  # fmt: skip
    m = doc["topics"]
    bad = {k: v for k, v in m.items() if v not in TOPIC_BY_TARGET}
    if bad:
        raise ValueError(
            f"topic map {str(path)!r}: unknown targets "
            + ", ".join(f"{k!r} = {v!r}" for k, v in bad.items())
            + f"; allowed: {', '.join(TOPIC_BY_TARGET)}"
        )
    return dict(m)


def _ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _vec(v) -> list:
    return [float(v.x), float(v.y), float(v.z)]


def _pose_matrix(p) -> np.ndarray:
    pos, q = _vec(p.position), [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
    T = np.eye(4)
    if not all(map(math.isfinite, pos + [float(x) for x in q])):
        return np.full((4, 4), np.nan)
    T[:3, :3] = rotation_from_quaternion(np.array(q, dtype=float))
    T[:3, 3] = pos
    return T


def _joint_values(msg, attr: str, where: str) -> np.ndarray:
    v = np.asarray(getattr(msg, attr), dtype=float)
    names = list(msg.name)
    if names and len(names) == len(v):
        idx = [int(m.group(1)) for m in (re.fullmatch(r"[Cc](\d+)", n) for n in names) if m]
        if len(idx) == len(names):
            v = v[np.argsort(idx)]
    if v.size == 0:
        raise ValueError(f"{where}: a JointState without {attr} values")
    return v


def _value(kind: str, msg, where: str, radius: float):
    """(ns, value) of one message for a conversion ``kind`` (None: nothing for it)."""
    if kind == topics.WRENCH:
        w = msg.wrench
        return _ns(msg.header), _vec(w.force) + _vec(w.torque)
    if kind == topics.FORCE:
        return _ns(msg.header), _vec(msg.wrench.force)
    if kind == topics.POSE:
        return _ns(msg.header), _pose_matrix(msg.pose)
    if kind == topics.EFFORT:
        return _ns(msg.header), _joint_values(msg, "effort", where)
    if kind == topics.CAPSTAN:
        return _ns(msg.header), _joint_values(msg, "position", where) * radius
    if kind == topics.RINGS:
        rings = {}
        for tr in msg.transforms:
            m = _RING.match(tr.child_frame_id)
            if m:
                rings[int(m.group(1))] = (_ns(tr.header), _vec(tr.transform.translation))
        if not rings:
            return None
        ns = {v[0] for v in rings.values()}
        return ns.pop(), [rings[k][1] for k in sorted(rings)]
    if kind == "fields":
        return _ns(msg.header), np.asarray(msg.data, dtype=float)
    raise AssertionError(kind)  # pragma: no cover


_TYPE_OF_KIND = {topics.WRENCH: "geometry_msgs/msg/WrenchStamped",
                 topics.FORCE: "geometry_msgs/msg/WrenchStamped",
                 topics.POSE: "geometry_msgs/msg/PoseStamped",
                 topics.EFFORT: "sensor_msgs/msg/JointState",
                 topics.CAPSTAN: "sensor_msgs/msg/JointState",
                 topics.RINGS: "tf2_msgs/msg/TFMessage", "fields": FIELDS_TYPE}  # fmt: skip


def _normal_type(name: str) -> str:
    """``pkg/msg/Type`` (ROS 1 style ``pkg/Type`` as well)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


def _parse_fields(text: str) -> list[tuple[str, str, tuple]]:
    out = []
    for part in filter(None, text.split(";")):
        name, dtype, tail = part.split(":")
        out.append((name, dtype, tuple(int(x) for x in tail.split("x")) if tail else ()))
    return out


class _Source:
    """The messages of an MCAP file or a rosbag2 folder: channels, metadata, decoded messages."""

    def __init__(self, path: Path):
        self.path = path
        self.where = f"{'rosbag2 folder' if path.is_dir() else 'MCAP file'} {str(path)!r}"

    def read(self, wanted: set[str]):
        """(channels {topic: (type, metadata)}, metadata {name: dict}, iterator of
        (topic, decoded message)) for the ``wanted`` topics."""
        if self.path.is_dir():
            return self._read_rosbag2(wanted)
        return self._read_mcap(wanted)

    def _read_mcap(self, wanted):
        reader_mod, decoder_mod = require("mcap.reader", "mcap_ros2.decoder")
        f = open(self.path, "rb")  # noqa: SIM115 - closed by the caller's generator
        try:
            reader = reader_mod.make_reader(f, decoder_factories=[decoder_mod.DecoderFactory()])
            summary = reader.get_summary()
            if summary is None:
                raise ValueError("no summary section (the file was not written to the end?)")
            chans = {c.topic: (summary.schemas[c.schema_id].name, dict(c.metadata))
                     for c in summary.channels.values()}  # fmt: skip
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except Exception as e:  # noqa: BLE001 - the mcap library's errors are many types
            f.close()
            raise ValueError(
                f"{self.where}: not a readable MCAP file ({type(e).__name__}: {e})"
            ) from None

        if not wanted:  # channels and metadata only
            f.close()
            return chans, meta, iter(())

        def messages():
            with f:
                for _, ch, _, dec in reader.iter_decoded_messages(topics=sorted(wanted)):
                    yield ch.topic, dec

        return chans, meta, messages()

    def _read_rosbag2(self, wanted):
        rosbag2, _ = require("rosbags.rosbag2", "rosbags.typesys")
        from ccrobot.interop.messages import typestore

        ts = typestore()
        try:
            reader = rosbag2.Reader(self.path)
            reader.open()
        except Exception as e:  # noqa: BLE001 - rosbags raises its own error types
            raise ValueError(f"{self.where}: not a readable rosbag2 folder ({e})") from None
        chans = {c.topic: (c.msgtype, {}) for c in reader.connections}
        if not wanted:  # the topics only
            reader.close()
            return chans, {}, iter(())

        def messages():
            try:
                conns = [c for c in reader.connections if c.topic in wanted]
                for conn, _, raw in reader.messages(connections=conns):
                    yield conn.topic, ts.deserialize_cdr(raw, conn.msgtype)
            finally:
                reader.close()

        return chans, {}, messages()


def recording_from_bag(
    path: str | Path,
    topic_map: dict[str, str] | None = None,
    *,
    capstan_radius: float | None = None,
    meta: dict | None = None,
) -> Recording:
    """Read an MCAP file or a rosbag2 folder into a session.

    Parameters
    ----------
    path : str or Path
    topic_map : dict, optional
        topic -> ``stream.dataset`` (:func:`load_topic_map`); default ccrobot's own topics
        (those present), with their ``fields`` topics and the recorded metadata and kind.
    capstan_radius : float, optional
        Capstan radius [m] for capstan angles (default: the file's, else 4 mm).
    meta : dict, optional
        Metadata of the session (merged over the file's).

    Raises
    ------
    FileNotFoundError, ValueError
        No such file; not MCAP / rosbag2; a mapped topic missing (all named in one line), of
        the wrong type, or with stamps that differ from the other topics of its stream.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"recording {str(path)!r} does not exist")
    src = _Source(path)
    default = topic_map is None
    tmap = default_topic_map() if default else dict(topic_map)
    chans, file_meta, _ = src.read(set())
    rec_meta = file_meta.get("ccrobot", {})
    if default:
        tmap = {k: v for k, v in tmap.items() if k in chans}
        for topic, (typ, cmeta) in chans.items():
            if typ == FIELDS_TYPE and "stream" in cmeta:
                tmap[topic] = f"{cmeta['stream']}.*fields"
    missing = sorted(set(tmap) - set(chans))
    if missing:
        raise ValueError(f"{src.where}: missing topics {', '.join(missing)} (topics in the file: "
                         f"{', '.join(sorted(chans)) or 'none'})")  # fmt: skip
    if not tmap:
        raise ValueError(f"{src.where}: none of ccrobot's topics is in the file; give a topic map")
    radius = capstan_radius or float(rec_meta.get("capstan_radius_m", topics.CAPSTAN_RADIUS))
    kinds = {}
    for topic, target in tmap.items():
        kind = "fields" if target.endswith(".*fields") else TOPIC_BY_TARGET[target].kind
        want, got = _TYPE_OF_KIND[kind], _normal_type(chans[topic][0])
        if got != want:
            raise ValueError(f"{src.where}: topic {topic!r} is {got}: {target} needs {want}")
        kinds[topic] = kind
    _, _, messages = src.read(set(tmap))
    got = {t: ([], []) for t in tmap}
    for topic, msg in messages:
        v = _value(kinds[topic], msg, f"{src.where}: topic {topic!r}", radius)
        if v is not None:
            got[topic][0].append(v[0])
            got[topic][1].append(v[1])
    streams = _assemble(src.where, tmap, got, chans)
    kind = rec_meta.get("kind", IMPORTED_KIND) if default else IMPORTED_KIND
    m = json.loads(rec_meta["meta"]) if default and "meta" in rec_meta else {}
    if not default:
        m["source"] = str(path)
    m.update(meta or {})
    try:
        return Recording(kind, streams, m)
    except ValueError as e:
        raise ValueError(f"{src.where}: {e}") from None


def _assemble(where: str, tmap: dict, got: dict, chans: dict) -> dict:
    by_stream: dict[str, list] = {}
    for topic, target in tmap.items():
        by_stream.setdefault(target.split(".")[0], []).append(topic)
    streams = {}
    for stream, tps in by_stream.items():
        ref = None
        data = {}
        for topic in tps:
            ns, vals = got[topic]
            if not ns:
                raise ValueError(f"{where}: topic {topic!r} has no messages")
            ns = np.asarray(ns, dtype=np.int64)
            if ref is None:
                ref = (topic, ns)
            elif ns.shape != ref[1].shape or np.any(ns != ref[1]):
                raise ValueError(
                    f"{where}: topics {ref[0]!r} ({ref[1].size} messages) and {topic!r} "
                    f"({ns.size}) map to stream {stream!r} but their header stamps differ: one "
                    "time base per stream"
                )
            target = tmap[topic]
            if target.endswith(".*fields"):
                flat = np.asarray(vals, dtype=float)
                col = 0
                for name, dtype, tail in _parse_fields(chans[topic][1].get("fields", "")):
                    k = int(np.prod(tail, dtype=int))
                    a = flat[:, col : col + k].reshape((len(flat), *tail))
                    data[name] = a.astype(dtype)
                    col += k
            else:
                data[target.split(".")[1]] = np.asarray(vals, dtype=float)
        try:
            streams[stream] = Stream(seconds_from_ns(ref[1]), data)
        except ValueError as e:
            raise ValueError(f"{where}: stream {stream!r}: {e}") from None
    return streams
