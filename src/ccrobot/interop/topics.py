"""The ROS 2 topics of a ccrobot session: which dataset travels on which topic, as which type.

One table, :data:`TOPICS`, read by the MCAP export, the MCAP / rosbag2 import (the default
topic map) and the live Foxglove sink; docs/interop.md lists it (a test checks the page
against it). Frames: ``base`` (the robot base frame) and ``ft_sensor`` (the F/T sensor frame
of the robot file); ``/tf`` carries the backbone points of the truth as frames ``ring_0`` ...
``ring_<R-1>`` (base, beam tips, tip) with axes parallel to ``base``: a session records the
points, not the ring orientations. Capstan joints carry angles, ``travel / capstan_radius``.

>>> TOPIC_BY_TARGET["ft.wrench"].name
'/ccrobot/ft/wrench'
>>> sorted({t.type for t in TOPICS})[:2]
['geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/WrenchStamped']
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BASE_FRAME",
    "CAPSTAN_NAMES",
    "CAPSTAN_RADIUS",
    "DERIVED_TOPICS",
    "FT_FRAME",
    "TOPICS",
    "TOPIC_BY_TARGET",
    "Topic",
    "cable_names",
    "fields_topic",
    "ring_names",
]

BASE_FRAME = "base"
FT_FRAME = "ft_sensor"
#: Capstan radius [m] of the capstan angles when the session's meta names none
#: (``capstan_radius_m``): the simulated bench's encoder (ccrobot.twin.sensors.EncoderSpec).
CAPSTAN_RADIUS = 4.0e-3
CAPSTAN_NAMES = ("capstan1", "capstan2", "capstan3", "capstan4")

WRENCH, FORCE, POSE, EFFORT, CAPSTAN, RINGS = (
    "wrench",
    "force",
    "pose",
    "effort",
    "capstan",
    "rings",
)


@dataclass(frozen=True)
class Topic:
    """One topic: ``name``, ROS 2 ``type``, the dataset ``stream.dataset`` it carries, the
    header's ``frame_id`` and the conversion ``kind`` (wrench: Fx..Mz; force: the force of a
    wrench, torque 0; pose: T_base_tip; effort: tensions C1..Cn; capstan: travel as angle;
    rings: backbone points as /tf frames)."""

    name: str
    type: str
    stream: str
    dataset: str
    frame_id: str
    kind: str

    @property
    def target(self) -> str:
        return f"{self.stream}.{self.dataset}"


_W, _P = "geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/PoseStamped"
_J = "sensor_msgs/msg/JointState"
TOPICS: tuple[Topic, ...] = (
    Topic("/ccrobot/ft/wrench", _W, "ft", "wrench", FT_FRAME, WRENCH),
    Topic("/ccrobot/gauges/tension", _J, "gauges", "tension", "", EFFORT),
    Topic("/ccrobot/reference/tension", _J, "reference", "tension", "", EFFORT),
    Topic("/ccrobot/encoder/capstans", _J, "encoder", "capstan_travel", "", CAPSTAN),
    Topic("/ccrobot/command/capstans", _J, "command", "capstan_travel", "", CAPSTAN),
    Topic("/ccrobot/tracker/tip_pose", _P, "tracker", "T_base_tip", BASE_FRAME, POSE),
    Topic("/ccrobot/estimate/contact_force", _W, "estimate", "force", BASE_FRAME, FORCE),
    Topic("/ccrobot/estimate/tip_pose", _P, "estimate", "T_base_tip", BASE_FRAME, POSE),
    Topic("/ccrobot/truth/tip_pose", _P, "truth", "T_base_tip", BASE_FRAME, POSE),
    Topic("/ccrobot/truth/tension", _J, "truth", "tension", "", EFFORT),
    Topic("/ccrobot/truth/base_wrench", _W, "truth", "base_wrench", FT_FRAME, WRENCH),
    Topic("/ccrobot/truth/contact_force", _W, "truth", "contact_force", BASE_FRAME, FORCE),
    Topic("/tf", "tf2_msgs/msg/TFMessage", "truth", "ring_position", BASE_FRAME, RINGS),
)
TOPIC_BY_TARGET = {t.target: t for t in TOPICS}

#: Topics drawn from the session for display only (not read back by the import).
DERIVED_TOPICS = {
    "/tf_static": "tf2_msgs/msg/TFMessage",  # base -> ft_sensor (the robot file's T_base_sensor)
    "/ccrobot/truth/markers": "visualization_msgs/msg/MarkerArray",  # backbone, true contact
    "/ccrobot/estimate/markers": "visualization_msgs/msg/MarkerArray",  # contact arrow, interval
}


def fields_topic(stream: str) -> str:
    """The topic of a stream's datasets that no standard type carries (ccrobot_msgs/Fields)."""
    return f"/ccrobot/{stream}/fields"


def cable_names(n: int) -> list[str]:
    """Joint names of the cable tensions: C1..Cn."""
    return [f"C{k}" for k in range(1, n + 1)]


def ring_names(n: int) -> list[str]:
    """Child frame names of the backbone points: ring_0 (base) .. ring_<n-1> (tip)."""
    return [f"ring_{k}" for k in range(n)]
