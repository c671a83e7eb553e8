"""Live streaming to Foxglove: a sink that the loop calls once per frame.

:class:`FoxgloveSink` serves the topics of :data:`ccrobot.interop.topics.TOPICS` (the same
names, types and frames as an exported MCAP file) on a Foxglove WebSocket server of the
Foxglove SDK (``foxglove-sdk``), bound to 127.0.0.1 by default. The loop calls
``publish(frame, estimate)`` on its own thread after each iteration; the sink serializes only
what is new (a stream's topic when the frame holds a new sample of it, the estimate when it
is valid, ``/tf`` and the markers at most ``marker_rate_hz``, split into small messages
sent one per frame) and hands the bytes to the SDK, whose own
threads send them: it never blocks on a client. Its cost per call is measured in
tests/interop/test_foxglove.py (docs/interop.md).

The interface any per-frame sink of the loop implements: ``publish(frame, estimate)``
(``frame``: :class:`ccrobot.frames.Frame`, ``estimate``: the loop's estimate with ``time``,
``valid``, ``tension``, ``T_base_tip``, ``contact_force``, ``ring_position``, ``contact``)
and ``close()``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ccrobot.interop import cdr, markers, topics
from ccrobot.interop.extra import require
from ccrobot.interop.messages import Builders, schema_text, serialize
from ccrobot.interop.topics import TOPIC_BY_TARGET

__all__ = ["FoxgloveSink", "quaternion_from_rotation_one"]


def quaternion_from_rotation_one(R) -> tuple[float, float, float, float]:
    """(x, y, z, w), w >= 0, of one rotation matrix (3, 3): the scalar fast path of
    :func:`ccrobot.interop.messages.quaternion_from_rotation` (same method; a test checks
    that they agree), about 10x faster for a single matrix."""
    m00, m01, m02 = float(R[0][0]), float(R[0][1]), float(R[0][2])
    m10, m11, m12 = float(R[1][0]), float(R[1][1]), float(R[1][2])
    m20, m21, m22 = float(R[2][0]), float(R[2][1]), float(R[2][2])
    tr = m00 + m11 + m22
    k = max(range(4), key=(tr, m00, m11, m22).__getitem__)
    if k == 0:
        s = math.sqrt(max(1.0 + tr, 0.0)) * 2.0
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif k == 1:
        s = math.sqrt(max(1.0 + m00 - m11 - m22, 0.0)) * 2.0
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif k == 2:
        s = math.sqrt(max(1.0 - m00 + m11 - m22, 0.0)) * 2.0
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = math.sqrt(max(1.0 - m00 - m11 + m22, 0.0)) * 2.0
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    n = math.sqrt(sum(x * x for x in q)) * (-1.0 if q[3] < 0 else 1.0)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _ns(t: float) -> int:
    return round(t * 1e9)


class FoxgloveSink:
    """A Foxglove WebSocket server fed by :meth:`publish` (see the module notes).

    Parameters
    ----------
    host : str
        Address to bind (default 127.0.0.1: this machine only).
    port : int
        TCP port (0: any free one; :attr:`port` tells which).
    capstan_radius : float
        Capstan radius [m] of the capstan angles.
    marker_rate_hz : float
        Most marker updates per second of frame time.

    Raises
    ------
    MissingExtraError
        ``foxglove-sdk`` (the ``interop`` extra) is not installed.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8765,
        *,
        capstan_radius: float = topics.CAPSTAN_RADIUS,
        marker_rate_hz: float = 20.0,
    ):
        (fg,) = require("foxglove")
        if not (math.isfinite(marker_rate_hz) and marker_rate_hz > 0):
            raise ValueError(f"marker_rate_hz = {marker_rate_hz!r}: must be > 0")
        self._ctx = fg.Context()
        self._b = Builders()
        self.radius = float(capstan_radius)
        self._marker_dt = 1.0 / marker_rate_hz
        self._last_marker = -math.inf
        self._jobs: list = []  # the display messages still to send, one per frame
        self._seen: dict[str, float] = {}
        self._ch = {}
        names = [(t.name, t.type) for t in topics.TOPICS] + list(topics.DERIVED_TOPICS.items())
        for name, typ in names:
            schema = fg.Schema(name=typ, encoding="ros2msg", data=schema_text(typ).encode())
            self._ch[name] = fg.Channel(name, schema=schema, message_encoding="cdr",
                                        context=self._ctx)  # fmt: skip
        self._types = dict(names)
        self._warm_up()
        self.server = fg.start_server(name="ccrobot", host=host, port=port, context=self._ctx)
        self.published = 0
        self._capstans = tuple(topics.CAPSTAN_NAMES)

    @staticmethod
    @functools.lru_cache(maxsize=8)
    def _cable_names(n: int) -> tuple:
        return tuple(topics.cable_names(n))

    def _warm_up(self) -> None:
        """Serialize one message of each type: rosbags generates a type's serializer on
        first use (milliseconds), and the one-``pack`` encoders build a layout per message
        shape; neither should fall on a loop iteration."""
        b, z3 = self._b, np.zeros((2, 3))
        for msg, typ in (
            (b.wrench_stamped(0, "", [0.0] * 6), "geometry_msgs/msg/WrenchStamped"),
            (b.pose_stamped(0, "", (0, 0, 0), (0, 0, 0, 1)), "geometry_msgs/msg/PoseStamped"),
            (b.joint_state(0, ["a"], position=[0.0], effort=[0.0]), "sensor_msgs/msg/JointState"),
            (b.tf_message(0, "", ["a"], [(0, 0, 0)]), "tf2_msgs/msg/TFMessage"),
            (markers.estimate_markers(b, 0, z3, 0.0, 0.0, 0.0, np.zeros(3)),
             "visualization_msgs/msg/MarkerArray"),
        ):  # fmt: skip
            serialize(msg, typ)

    def reset(self) -> None:
        """Forget what was sent: the next :meth:`publish` sends every stream anew."""
        self._seen.clear()
        self._jobs = []
        self._last_marker = -math.inf

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.port)

    def _log(self, name: str, msg, ns: int) -> None:
        self._ch[name].log(serialize(msg, self._types[name]), log_time=ns)
        self.published += 1

    def _log_bytes(self, name: str, data: bytes, ns: int) -> None:
        self._ch[name].log(data, log_time=ns)
        self.published += 1

    def _new(self, stream: str, frame) -> float | None:
        t = frame.stamps.get(stream, math.nan)
        if t is None or not math.isfinite(t) or self._seen.get(stream) == t:
            return None
        self._seen[stream] = t
        return t

    def _pose(self, name: str, ns: int, T) -> None:
        T = np.asarray(T)
        if not np.all(np.isfinite(T)):
            return
        self._log_bytes(name, cdr.pose_stamped(ns, topics.BASE_FRAME, T[:3, 3],
                                               quaternion_from_rotation_one(T)), ns)  # fmt: skip

    def publish(self, frame, estimate) -> None:
        """Send what ``frame`` and ``estimate`` hold that is new (one loop iteration)."""
        t = self._new("ft", frame)
        if t is not None and frame.wrench is not None:
            ns = _ns(t)
            self._log_bytes(
                "/ccrobot/ft/wrench", cdr.wrench_stamped(ns, topics.FT_FRAME, frame.wrench), ns
            )
        t = self._new("gauges", frame)
        tension = getattr(estimate, "tension", None) if estimate is not None else None
        tension = tension if tension is not None else frame.tension
        if t is not None and tension is not None:
            ns = _ns(t)
            self._log_bytes("/ccrobot/gauges/tension", cdr.joint_state(
                ns, "", self._cable_names(len(tension)), effort=tension), ns)  # fmt: skip
        for stream, value in (("encoder", frame.capstan_travel),
                              ("command", frame.capstan_travel_command)):  # fmt: skip
            t = self._new(stream, frame) if stream in frame.stamps else frame.time
            if t is not None and value is not None:
                name = TOPIC_BY_TARGET[f"{stream}.capstan_travel"].name
                ang = np.asarray(value, dtype=float) / self.radius
                ns = _ns(t)
                self._log_bytes(name, cdr.joint_state(ns, "", self._capstans, position=ang), ns)
        t = self._new("tracker", frame)
        if t is not None and frame.T_base_tip is not None:
            self._pose("/ccrobot/tracker/tip_pose", _ns(t), frame.T_base_tip)
        truth = frame.truth
        t = self._new("truth", frame) if truth is not None else None
        if t is not None:
            if "T_base_tip" in truth:
                self._pose("/ccrobot/truth/tip_pose", _ns(t), truth["T_base_tip"])
            if "contact_force" in truth:
                f = list(map(float, truth["contact_force"])) + [0.0, 0.0, 0.0]
                ns = _ns(t)
                self._log_bytes("/ccrobot/truth/contact_force",
                                cdr.wrench_stamped(ns, topics.BASE_FRAME, f), ns)  # fmt: skip
        if estimate is not None and estimate.valid:
            ns = _ns(estimate.time)
            if estimate.contact_force is not None:
                f = list(map(float, estimate.contact_force)) + [0.0, 0.0, 0.0]
                self._log_bytes("/ccrobot/estimate/contact_force",
                                cdr.wrench_stamped(ns, topics.BASE_FRAME, f), ns)  # fmt: skip
            if estimate.T_base_tip is not None:
                self._pose("/ccrobot/estimate/tip_pose", ns, estimate.T_base_tip)
        if not self._jobs and frame.time >= self._last_marker + self._marker_dt:
            self._last_marker = frame.time
            self._jobs = self._display_jobs(frame, estimate)
        if self._jobs:
            # one small display message per frame: no frame pays for the whole scene
            self._jobs.pop(0)()

    #: Most backbone points (ring frames, line-strip points) in one display message.
    CHUNK = 9

    def _display_jobs(self, frame, estimate) -> list:
        """The display messages of this instant, each a callable that sends one: /tf in
        chunks of ring frames, the backbone in pieces, the true and the estimated contact."""
        b, ns = self._b, _ns(frame.time)
        truth = frame.truth or {}
        pts = getattr(estimate, "ring_position", None) if estimate is not None else None
        if pts is None:
            pts = truth.get("ring_position")
        if pts is None:
            return []
        pts = np.asarray(pts, dtype=float)
        names = topics.ring_names(len(pts))
        jobs = []
        n, c = len(pts), self.CHUNK
        for k in range(0, n, c):
            jobs.append(lambda k=k: self._log(
                "/tf", b.tf_message(ns, topics.BASE_FRAME, names[k:k + c], pts[k:k + c].tolist()), ns))  # fmt: skip
        for piece, k in enumerate(range(0, n - 1, c)):  # pieces share their end points
            jobs.append(lambda piece=piece, k=k: self._log("/ccrobot/truth/markers", b.MarkerArray(
                [markers.backbone_marker(b, ns, pts[k:k + c + 1], piece)]), ns))  # fmt: skip
        cf = truth.get("contact_force")
        if cf is not None:
            cs = float(truth.get("contact_s", math.nan))
            jobs.append(lambda: self._log("/ccrobot/truth/markers", b.MarkerArray(
                [markers.contact_arrow(b, ns, "contact_truth", pts, cs, cf)]), ns))  # fmt: skip
        ce = getattr(estimate, "contact", None)
        if ce is not None and estimate.valid:
            jobs.append(lambda: self._log("/ccrobot/estimate/markers", markers.estimate_markers(
                b, ns, pts, float(ce.s), float(ce.s_low), float(ce.s_high),
                np.asarray(ce.force)), ns))  # fmt: skip
        return jobs

    def close(self) -> None:
        """Stop the server."""
        self.server.stop()

    def __call__(self, estimate, stats) -> None:  # pragma: no cover - not a subscriber
        raise TypeError("FoxgloveSink is a per-frame sink: call publish(frame, estimate)")
