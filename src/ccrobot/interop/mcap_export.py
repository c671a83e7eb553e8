"""A session (:class:`ccrobot.frames.Recording`) to an MCAP file of ROS 2 messages.

Each dataset of :data:`ccrobot.interop.topics.TOPICS` that the session holds becomes one
topic (standard ROS 2 types, CDR, ``ros2msg`` schemas in the file); the datasets of a stream
that no standard type carries travel on ``/ccrobot/<stream>/fields``
(``ccrobot_msgs/msg/Fields``, its schema in the file too), so that the import gives the
session back; ``/tf_static``, ``/ccrobot/truth/markers`` and ``/ccrobot/estimate/markers``
are drawn for display. Header stamps and log times are the stream times in integer
nanoseconds. The file's metadata records ``ccrobot`` (format, kind, the session's meta as
JSON, capstan radius) and ``ccrobot.units`` (topic -> units).

Messages are serialized by :func:`ccrobot.interop.messages.serialize` (one-``pack`` encoders
for the common types, ``rosbags`` for the rest) and written by the ``mcap`` writer (zstd chunks) into
a temporary file renamed over the target (:func:`ccrobot.files.atomic_write`).
"""

from __future__ import annotations

import gc
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccrobot.files import atomic_write
from ccrobot.frames import SCHEMA, Recording
from ccrobot.interop import markers, topics
from ccrobot.interop.extra import require
from ccrobot.interop.messages import (
    FIELDS_TYPE,
    Builders,
    ns_from_seconds,
    quaternion_from_rotation,
    schema_text,
    serialize,
    typestore,
)
from ccrobot.interop.topics import TOPICS, Topic

__all__ = ["FORMAT", "FORMAT_VERSION", "ExportSummary", "export_mcap", "fields_spec"]

FORMAT = "ccrobot.mcap"
FORMAT_VERSION = 1
#: Marker topics are drawn at most this often [Hz] of session time (display only).
MARKER_RATE_HZ = 50.0


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_mcap` wrote: the path and the message count per topic."""

    path: Path
    counts: dict

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def fields_spec(recording: Recording, stream: str) -> list[tuple[str, str, tuple]]:
    """(name, dtype, tail shape) of the datasets of ``stream`` without a standard topic."""
    covered = {t.dataset for t in TOPICS if t.stream == stream}
    s = recording[stream]
    return [(k, str(a.dtype), a.shape[1:]) for k, a in s.data.items() if k not in covered]


def _spec_text(spec) -> str:
    return ";".join(f"{n}:{dt}:{'x'.join(map(str, tail))}" for n, dt, tail in spec)


def _pose_rows(T: np.ndarray):
    ok = np.all(np.isfinite(T.reshape(len(T), -1)), axis=1)
    p = np.full((len(T), 3), np.nan)
    q = np.full((len(T), 4), np.nan)
    p[ok] = T[ok, :3, 3]
    if ok.any():
        q[ok] = quaternion_from_rotation(T[ok, :3, :3])
    return p.tolist(), q.tolist()


def _messages(b: Builders, topic: Topic, ns: np.ndarray, a: np.ndarray, radius: float) -> list:
    nsl = ns.tolist()
    k = topic.kind
    if k == topics.WRENCH:
        return [
            b.wrench_stamped(t, topic.frame_id, w) for t, w in zip(nsl, a.tolist(), strict=True)
        ]
    if k == topics.FORCE:
        z = [0.0, 0.0, 0.0]
        return [
            b.wrench_stamped(t, topic.frame_id, f + z) for t, f in zip(nsl, a.tolist(), strict=True)
        ]
    if k == topics.POSE:
        p, q = _pose_rows(a)
        return [
            b.pose_stamped(t, topic.frame_id, pi, qi) for t, pi, qi in zip(nsl, p, q, strict=True)
        ]
    if k == topics.EFFORT:
        names = topics.cable_names(a.shape[1])
        a = np.ascontiguousarray(a, dtype=np.float64)
        return [b.joint_state(t, names, effort=row) for t, row in zip(nsl, a, strict=True)]
    if k == topics.CAPSTAN:
        ang = np.ascontiguousarray(a / radius, dtype=np.float64)
        return [
            b.joint_state(t, topics.CAPSTAN_NAMES, position=row)
            for t, row in zip(nsl, ang, strict=True)
        ]
    if k == topics.RINGS:
        names = topics.ring_names(a.shape[1])
        return [
            b.tf_message(t, topic.frame_id, names, pts)
            for t, pts in zip(nsl, a.tolist(), strict=True)
        ]
    raise AssertionError(k)  # pragma: no cover - every kind of TOPICS is handled above


def _throttle(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of the samples at least 1 / rate_hz after the previous kept one."""
    keep, last = [], -math.inf
    for i, ti in enumerate(t.tolist()):
        if ti >= last + 1.0 / rate_hz:
            keep.append(i)
            last = ti
    return np.array(keep, dtype=int)


def _marker_messages(b: Builders, rec: Recording) -> dict:
    """topic -> list of (ns, MarkerArray)."""
    out = {}
    truth = rec.streams.get("truth")
    if truth is None or "ring_position" not in truth:
        return out
    pts = truth["ring_position"]
    t_truth = truth.time
    idx = _throttle(t_truth, MARKER_RATE_HZ)
    has_c = "contact_force" in truth and "contact_s" in truth
    msgs = []
    for i in idx.tolist():
        cf = truth["contact_force"][i] if has_c else None
        cs = float(truth["contact_s"][i]) if has_c else math.nan
        msgs.append((int(ns_from_seconds(t_truth[i])),
                     markers.truth_markers(b, int(ns_from_seconds(t_truth[i])), pts[i], cs, cf)))  # fmt: skip
    out["/ccrobot/truth/markers"] = msgs
    est = rec.streams.get("estimate")
    need = ("force", "s", "s_low", "s_high")
    if est is not None and all(k in est for k in need):
        j = np.searchsorted(t_truth, est.time, side="right") - 1
        msgs = []
        for i in _throttle(est.time, MARKER_RATE_HZ).tolist():
            ns = int(ns_from_seconds(est.time[i]))
            p = pts[j[i]] if j[i] >= 0 else None
            msgs.append((ns, markers.estimate_markers(
                b, ns, p, float(est["s"][i]), float(est["s_low"][i]), float(est["s_high"][i]),
                est["force"][i])))  # fmt: skip
        out["/ccrobot/estimate/markers"] = msgs
    return out


#: The model's cable paths (display only): the session robot's statics at the cable tensions.
MODEL_CABLES_TOPIC = "/ccrobot/model/cables"


def _cable_messages(b: Builders, rec: Recording) -> list:
    """(ns, MarkerArray) of the eight cable paths that the session robot's model gives at the
    recorded tensions (the truth's, else the gauges'), at most ``MARKER_RATE_HZ``: sessions
    record no cable paths. Empty without a loadable robot or tensions; frames whose tensions
    are not finite and >= 0, or whose solve does not converge, are left out."""
    from ccrobot.robot import load_robot
    from ccrobot.statics import Solver

    src = next((rec.streams[n] for n in ("truth", "gauges")
                if n in rec.streams and "tension" in rec.streams[n]), None)  # fmt: skip
    name = rec.meta.get("robot")
    if src is None or not isinstance(name, str) or not name:
        return []
    try:
        robot = load_robot(name)
    except (ValueError, OSError):
        return []
    idx = _throttle(src.time, MARKER_RATE_HZ)
    T = np.asarray(src["tension"], dtype=float)[idx]
    ok = np.all(np.isfinite(T) & (T >= 0.0), axis=1)
    if T.ndim != 2 or T.shape[1] != 8 or not ok.any():
        return []
    res = Solver(robot).solve(T[ok])
    out = []
    for k, i in enumerate(idx[ok].tolist()):
        if bool(res.converged[k]):
            ns = int(ns_from_seconds(src.time[i]))
            out.append((ns, markers.cable_markers(b, ns, res.cable_points[k])))
    return out


def _static_tf(b: Builders, rec: Recording, ns0: int):
    """/tf_static base -> ft_sensor from the session's robot preset (None if it has none)."""
    from ccrobot.robot import load_robot

    name = rec.meta.get("robot")
    try:
        robot = load_robot(name) if isinstance(name, str) else None
    except (OSError, ValueError):
        robot = None
    if robot is None:
        return None
    T = np.asarray(robot.T_base_sensor, dtype=float)
    q = quaternion_from_rotation(T[:3, :3])
    V, Q = b.Vector3, b.Quaternion
    tr = b.Transform(V(*map(float, T[:3, 3])), Q(*map(float, q)))
    return b.TFMessage([b.TransformStamped(b.header(ns0, topics.BASE_FRAME), topics.FT_FRAME, tr)])


def _check_times(rec: Recording) -> None:
    for name, s in rec.streams.items():
        if s.time[0] < 0:
            raise ValueError(
                f"stream {name!r}: time starts at {float(s.time[0])!r} s: MCAP log times are unsigned "
                "(must be >= 0 s)"
            )


def export_mcap(
    recording: Recording, path: str | Path, *, capstan_radius: float | None = None
) -> ExportSummary:
    """Write ``recording`` to ``path`` as MCAP (see the module notes); replaces ``path``.

    Parameters
    ----------
    recording : Recording
        A twin session, a runtime log or any session of the common format.
    path : str or Path
        The ``.mcap`` file.
    capstan_radius : float, optional
        Capstan radius [m] of the capstan angles; default the session's
        ``meta["capstan_radius_m"]``, else :data:`ccrobot.interop.topics.CAPSTAN_RADIUS`.

    Raises
    ------
    MissingExtraError
        The ``interop`` extra is not installed.
    ValueError
        A stream that starts before 0 s, a capstan radius that is not > 0.
    """
    mcap_writer, _ = require("mcap.writer", "rosbags.typesys")
    radius = capstan_radius if capstan_radius is not None else recording.meta.get(
        "capstan_radius_m", topics.CAPSTAN_RADIUS)  # fmt: skip
    if not (isinstance(radius, int | float) and math.isfinite(radius) and radius > 0):
        raise ValueError(f"capstan radius = {radius!r} m: must be > 0")
    _check_times(recording)
    # The plan holds every message (about 290,000 objects for a 34 s session), none of them in
    # a reference cycle; the cyclic collector's passes over them cost as much CPU as the
    # export itself (measured: 8.7-10.8 s with it, 5.4 s without), so it pauses meanwhile.
    paused = gc.isenabled()
    gc.disable()
    try:
        return _export(mcap_writer, recording, Path(path), float(radius))
    finally:
        if paused:
            gc.enable()


def _export(mcap_writer, recording: Recording, path: Path, radius: float) -> ExportSummary:
    typestore()
    b = Builders()
    # (topic, type, channel metadata, [(ns, message)]) in a fixed order
    plan = []
    for topic in TOPICS:
        s = recording.streams.get(topic.stream)
        if s is None or topic.dataset not in s.data:
            continue
        ns = ns_from_seconds(s.time)
        msgs = _messages(b, topic, ns, s.data[topic.dataset], float(radius))
        unit = SCHEMA[topic.stream][topic.dataset].unit
        meta = {"stream": topic.stream, "dataset": topic.dataset, "unit": unit}
        plan.append((topic.name, topic.type, meta, list(zip(ns.tolist(), msgs, strict=True))))
    for stream, s in recording.streams.items():
        spec = fields_spec(recording, stream)
        if not spec:
            continue
        ns = ns_from_seconds(s.time)
        flat = np.concatenate([s.data[n].reshape(len(ns), -1).astype(np.float64) for n, _, _ in spec],
                              axis=1)  # fmt: skip
        msgs = [b.fields(t, row) for t, row in zip(ns.tolist(), flat, strict=True)]
        meta = {"stream": stream, "fields": _spec_text(spec)}
        plan.append((topics.fields_topic(stream), FIELDS_TYPE, meta,
                     list(zip(ns.tolist(), msgs, strict=True))))  # fmt: skip
    ns0 = min((int(ns_from_seconds(s.time[0])) for s in recording.streams.values()), default=0)
    static = _static_tf(b, recording, ns0)
    if static is not None:
        plan.append(("/tf_static", "tf2_msgs/msg/TFMessage", {}, [(ns0, static)]))
    for name, msgs in _marker_messages(b, recording).items():
        plan.append((name, "visualization_msgs/msg/MarkerArray", {}, msgs))
    cables = _cable_messages(b, recording)
    if cables:
        plan.append((MODEL_CABLES_TOPIC, "visualization_msgs/msg/MarkerArray", {}, cables))
    return _write(mcap_writer, path, recording, plan, radius)


def _write(mcap_writer, path: Path, rec: Recording, plan: list, radius: float) -> ExportSummary:
    with atomic_write(path, "wb") as f:
        w = mcap_writer.Writer(f, compression=mcap_writer.CompressionType.ZSTD)
        w.start(profile="ros2", library="ccrobot")
        schemas: dict[str, int] = {}
        chans, times, order = [], [], []
        for k, (name, typ, meta, msgs) in enumerate(plan):
            if typ not in schemas:
                schemas[typ] = w.register_schema(typ, "ros2msg", schema_text(typ).encode())
            chans.append(w.register_channel(name, "cdr", schemas[typ], metadata=meta))
            times.extend(ns for ns, _ in msgs)
            order.extend((k, i) for i in range(len(msgs)))
        seq = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
        counters = [0] * len(plan)
        for j in seq.tolist():
            k, i = order[j]
            ns, msg = plan[k][3][i]
            data = serialize(msg, plan[k][1])
            counters[k] += 1
            w.add_message(chans[k], log_time=ns, data=data, publish_time=ns, sequence=counters[k])
        w.add_metadata("ccrobot", {
            "format": FORMAT, "format_version": str(FORMAT_VERSION), "kind": rec.kind,
            "meta": json.dumps(rec.meta), "capstan_radius_m": repr(radius),
        })  # fmt: skip
        units = {name: meta.get("unit", "") for name, _, meta, _ in plan if meta.get("unit")}
        units["header.stamp"] = "ns (stream time)"
        units["capstan joints"] = "rad (travel / capstan_radius_m)"
        w.add_metadata("ccrobot.units", units)
        w.finish()
    return ExportSummary(path, {p[0]: len(p[3]) for p in plan})
