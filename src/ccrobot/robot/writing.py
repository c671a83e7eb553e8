"""Robot files written from a :class:`Robot`: the inverse of :mod:`ccrobot.robot.loading`.

SI values are converted to the file's designer units (mm, deg, GPa) here, once; every float
is written with 12 significant digits, so ``load_robot`` of the text gives back the robot to
a relative 1e-12. Comment lines (provenance) go at the top.
"""

from __future__ import annotations

import math

import numpy as np

from ccrobot.robot.description import Robot
from ccrobot.units import DEG, MM

__all__ = ["toml_from_robot"]

GPA = 1e9


def _num(v: float) -> str:
    """A TOML float that reads back to ``v`` within 1e-12 relative (never an integer: the
    loader takes both, but a float stays a float)."""
    text = f"{float(v):.12g}"
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text


def _str(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def _list(values, fmt=_num) -> str:
    return "[" + ", ".join(fmt(v) for v in values) + "]"


def _rpy_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] with R = Rz(yaw) Ry(pitch) Rx(roll) (as the loader)."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def toml_from_robot(robot: Robot, comments: tuple[str, ...] | list[str] = ()) -> str:
    """The robot file (TOML text, designer units) of ``robot``, ``comments`` first (each a
    line, written after ``# ``).

    Examples
    --------
    >>> import tomllib
    >>> from ccrobot.robot import load_robot
    >>> from ccrobot.robot.loading import robot_from_toml_dict
    >>> r = load_robot("dual")
    >>> robot_from_toml_dict(tomllib.loads(toml_from_robot(r))) == r
    True
    """
    out = [f"# {c}".rstrip() for line in comments for c in str(line).splitlines()]
    m, c = robot.material, robot.cables
    out += [
        f"name = {_str(robot.name)}",
        f"description = {_str(robot.description)}",
        f"outer_diameter_mm = {_num(robot.outer_diameter / MM)}",
        f"tip_cap_length_mm = {_num(robot.tip_cap_length / MM)}",
        "",
        "[material]",
        f"model = {_str(m.model)}",
        f"E_GPa = {_num(m.E / GPA)}",
        f"nu = {_num(m.nu)}",
    ]
    if m.model == "superelastic":
        out += [f"E_m_GPa = {_num(m.E_m / GPA)}", f"eps_onset = {_num(m.eps_onset)}"]
    out += [
        f"strain_limit = {_num(m.strain_limit)}",
        "",
        "[cables]",
        f"angles_deg = {_list([a / DEG for a in c.angles])}",
        f"pitch_diameter_mm = {_num(2 * c.pitch_radius / MM)}",
        f"channel_bottom_mm = {_num(c.channel_bottom / MM)}",
        f"channel_height_mm = {_num(c.channel_height / MM)}",
        f"channel_parity = {_list(c.channel_parity, str)}",
        f"end_segment = {_list([e + 1 for e in c.end_segment], str)}",
        f"mu = {_num(c.mu)}",
        f"drive_compliance_mm_per_N = {_num(c.drive_compliance / MM)}",
        "",
    ]
    T = np.asarray(robot.T_base_sensor, dtype=float)
    out += [
        "[ft_sensor]",
        f"position_mm = {_list(T[:3, 3] / MM)}",
        f"rpy_deg = {_list([a / DEG for a in _rpy_from_rotation(T[:3, :3])])}",
        f"carries = {_str(robot.ft_sensor_carries)}",
    ]
    for s in robot.segments:
        out += [
            "",
            "[[segment]]",
            f"name = {_str(s.name)}",
            f"n_beams = {s.n_beams}",
            f"beam_height_mm = {_num(s.beam_height / MM)}",
            f"beam_thickness_mm = {_num(s.beam_thickness / MM)}",
            f"beam_depth_mm = {_num(s.beam_depth / MM)}",
            f"ring_length_mm = {_num(s.ring_length / MM)}",
            f"gap_mm = {_num(s.gap / MM)}",
            f"twist_deg = {_num(s.twist / DEG)}",
            f"root_length_mm = {_num(s.root_length / MM)}",
        ]
        if s.beam_thickness_factors:
            out.append(f"beam_thickness_factors = {_list(s.beam_thickness_factors)}")
        if s.rim_radius is not None:
            out.append(f"rim_radius_mm = {_num(s.rim_radius / MM)}")
        if s.notch_gap is not None:
            out.append(f"notch_gap_mm = {_num(s.notch_gap / MM)}")
    return "\n".join(out) + "\n"
