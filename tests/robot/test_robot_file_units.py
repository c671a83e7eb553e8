"""The unit of every robot-file key, and every key with a non-default value (issue 10).

For each key the loader accepts (``ccrobot.robot.loading``), the ``dual`` preset's text is
edited to give that key a non-default value (the line replaced, or added to its table) and the
loaded robot must hold exactly that value converted to SI: mm -> m (x 1e-3), deg -> rad
(x pi / 180), GPa -> Pa (x 1e9), a diameter -> a radius (/ 2), 1-based segment numbers ->
0-based, dimensionless keys unchanged. The other keys must keep their preset values. Every key
of the loader and every key the presets README documents must be covered here.
"""

from __future__ import annotations

import math
import re
from importlib import resources

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ccrobot
from ccrobot.robot import loading

MM, DEG, GPA = 1e-3, math.pi / 180, 1e9


def preset_text(name="dual"):
    return resources.files("ccrobot.robot").joinpath(f"presets/{name}.toml").read_text()


def set_key(text, table, key, value):
    """``text`` with ``key = value`` in ``table`` ("" top level, "material", "cables",
    "ft_sensor", "segment" = the first [[segment]]): the key's line replaced, else added
    right after the table's header (or before the first table, top level)."""
    lines = text.splitlines()
    header = {"": None, "segment": "[[segment]]"}.get(table, f"[{table}]")
    start = 0 if header is None else lines.index(header) + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("[")), len(lines))
    for i in range(start, end):
        if re.match(rf"{re.escape(key)}\s*=", lines[i]):
            lines[i] = f"{key} = {value}"
            break
    else:
        lines.insert(start if header is not None else end, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def load_text(tmp_path, text):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return ccrobot.load_robot(path)


SEG = "segment"
ROT = Rotation.from_euler("ZYX", [30.0, 20.0, 10.0], degrees=True).as_matrix()  # yaw, pitch, roll

# (table, key, new value in the file, what the loaded robot must hold (SI), accessor)
CASES = [
    ("", "name", '"renamed"', "renamed", lambda r: r.name),
    ("", "description", '"a description"', "a description", lambda r: r.description),
    ("", "outer_diameter_mm", "4.2", 4.2 * MM, lambda r: r.outer_diameter),
    ("", "tip_cap_length_mm", "1.3", 1.3 * MM, lambda r: r.tip_cap_length),
    ("material", "model", '"linear"', "linear", lambda r: r.material.model),
    ("material", "E_GPa", "61.5", 61.5 * GPA, lambda r: r.material.E),
    ("material", "nu", "0.33", 0.33, lambda r: r.material.nu),
    ("material", "E_m_GPa", "5.5", 5.5 * GPA, lambda r: r.material.E_m),
    ("material", "eps_onset", "0.015", 0.015, lambda r: r.material.eps_onset),
    ("material", "strain_limit", "0.065", 0.065, lambda r: r.material.strain_limit),
    (
        "cables",
        "angles_deg",
        "[0, 40, 90, 135, 180, 225, 270, 320]",
        tuple(a * DEG for a in (0, 40, 90, 135, 180, 225, 270, 320)),
        lambda r: r.cables.angles,
    ),
    ("cables", "pitch_diameter_mm", "2.4", 1.2 * MM, lambda r: r.cables.pitch_radius),
    ("cables", "channel_bottom_mm", "0.1", 0.1 * MM, lambda r: r.cables.channel_bottom),
    ("cables", "channel_height_mm", "0.55", 0.55 * MM, lambda r: r.cables.channel_height),
    (
        "cables",
        "channel_parity",
        "[1, 0, 1, 0, 1, 0, 1, 0]",
        (1, 0, 1, 0, 1, 0, 1, 0),
        lambda r: r.cables.channel_parity,
    ),
    (
        "cables",
        "end_segment",
        "[2, 2, 1, 1, 2, 2, 1, 1]",
        (1, 1, 0, 0, 1, 1, 0, 0),
        lambda r: r.cables.end_segment,
    ),
    ("cables", "mu", "0.11", 0.11, lambda r: r.cables.mu),
    (
        "cables",
        "drive_compliance_mm_per_N",
        "0.25",
        0.25e-3,  # m/N
        lambda r: r.cables.drive_compliance,
    ),
    (
        "ft_sensor",
        "position_mm",
        "[1.5, -2.0, 30.0]",
        (1.5 * MM, -2.0 * MM, 30.0 * MM),
        lambda r: tuple(np.asarray(r.T_base_sensor)[:3, 3]),
    ),
    (
        "ft_sensor",
        "rpy_deg",
        "[10.0, 20.0, 30.0]",
        tuple(map(tuple, ROT)),
        lambda r: tuple(map(tuple, np.asarray(r.T_base_sensor)[:3, :3])),
    ),
    ("ft_sensor", "carries", '"robot"', "robot", lambda r: r.ft_sensor_carries),
    (SEG, "name", '"P"', "P", lambda r: r.segments[0].name),
    (SEG, "n_beams", "10", 10, lambda r: r.segments[0].n_beams),
    (SEG, "beam_height_mm", "0.8", 0.8 * MM, lambda r: r.segments[0].beam_height),
    (SEG, "beam_thickness_mm", "0.55", 0.55 * MM, lambda r: r.segments[0].beam_thickness),
    (SEG, "beam_depth_mm", "0.3", 0.3 * MM, lambda r: r.segments[0].beam_depth),
    (SEG, "ring_length_mm", "1.1", 1.1 * MM, lambda r: r.segments[0].ring_length),
    (SEG, "gap_mm", "0.5", 0.5 * MM, lambda r: r.segments[0].gap),
    (SEG, "twist_deg", "30.0", 30.0 * DEG, lambda r: r.segments[0].twist),
    (SEG, "root_length_mm", "0.18", 0.18 * MM, lambda r: r.segments[0].root_length),
    (
        SEG,
        "beam_thickness_factors",
        "[0.98, 1.02, 1.0, 1.01, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.03]",
        (0.98, 1.02, 1.0, 1.01, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.03),
        lambda r: r.segments[0].beam_thickness_factors,
    ),
    (SEG, "rim_radius_mm", "1.6", 1.6 * MM, lambda r: r.segments[0].rim_radius),
    (SEG, "notch_gap_mm", "0.5", 0.5 * MM, lambda r: r.segments[0].notch_gap),
]


def _close(a, b):
    if a is None or b is None or (isinstance(b, str | int) and not isinstance(b, float)):
        return a == b
    if np.shape(a) != np.shape(b):
        return False
    return np.allclose(
        np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=1e-12, atol=1e-15
    )


@pytest.mark.parametrize(
    ("table", "key", "value", "expected", "get"),
    CASES,
    ids=[f"{t or 'top'}.{k}" for t, k, *_ in CASES],
)
def test_every_key_reaches_the_robot_in_si(tmp_path, table, key, value, expected, get):
    base = ccrobot.load_robot("dual")
    robot = load_text(tmp_path, set_key(preset_text(), table, key, value))
    assert not _close(get(base), expected), "the test value must differ from the preset's"
    assert _close(get(robot), expected), f"{key}: {get(robot)!r}, expected {expected!r} (SI)"
    # only that key changed: every other case's accessor reads the preset value
    for t, k, _, _, other in CASES:
        if (t, k) != (table, key) and not _coupled(key, k):
            assert _close(other(robot), other(base)), f"{key} also changed {t}.{k}"


def _coupled(changed, other):
    """Keys whose values another key legitimately changes (n_beams sets the factor count)."""
    return {changed, other} == {"n_beams", "beam_thickness_factors"}


@pytest.mark.parametrize(
    ("table", "key", "old", "new", "factor", "get"),
    [
        ("", "outer_diameter_mm", 3.5, 7.0, 2.0, lambda r: r.outer_diameter),
        ("cables", "pitch_diameter_mm", 2.6, 1.3, 0.5, lambda r: r.cables.pitch_radius),
        (SEG, "beam_height_mm", 0.7, 1.4, 2.0, lambda r: r.segments[0].beam_height),
        (SEG, "twist_deg", 0.0, 90.0, None, lambda r: r.segments[0].twist),
    ],
)
def test_a_change_in_the_file_scales_the_si_value_by_the_same_factor(
    tmp_path, table, key, old, new, factor, get
):
    """Linear keys: doubling (halving) the file value doubles (halves) the SI value; the
    twist: 90 deg is pi / 2 rad."""
    base = ccrobot.load_robot("dual")
    robot = load_text(tmp_path, set_key(preset_text(), table, key, repr(new)))
    if factor is None:
        assert get(robot) == pytest.approx(math.pi / 2, abs=1e-15)  # [rad]
    else:
        assert get(robot) == pytest.approx(factor * get(base), rel=1e-12)


def test_every_loader_key_is_covered():
    covered = {(t, k) for t, k, *_ in CASES}
    tables = {
        "": loading._TOP_KEYS - {"material", "cables", "ft_sensor", "segment"},
        "material": loading._MATERIAL_KEYS,
        "cables": loading._CABLE_KEYS,
        "ft_sensor": loading._SENSOR_KEYS,
        SEG: loading._SEGMENT_KEYS,
    }
    keys = {(t, k) for t, ks in tables.items() for k in ks}
    assert keys == covered


def test_every_documented_key_is_covered():
    """The provenance table of the presets README names each key as ``table.key`` (or a
    top-level ``key``); every one of them has a case above."""
    readme = resources.files("ccrobot.robot").joinpath("presets/README.md").read_text()
    table = readme.split("| key (file) |", 1)[1].split("\n## ", 1)[0]
    documented = set()
    for row in table.splitlines()[2:]:
        if not row.startswith("| `"):
            continue
        first = row.split("|")[1]
        names = re.findall(r"`([^`]+)`", first)
        prefix = ""
        for name in names:
            t, _, k = name.rpartition(".")
            prefix = t or prefix  # "`ft_sensor.position_mm`, `rpy_deg`": rpy_deg in ft_sensor
            documented.add((prefix if t or prefix else "", k))
    assert len(documented) >= 25
    covered = {(t, k) for t, k, *_ in CASES}
    assert documented <= covered, sorted(documented - covered)


def test_set_key_edits_the_right_table():
    text = set_key(preset_text(), SEG, "gap_mm", "2.5")
    robot = ccrobot.load_robot("dual")
    assert text.count("gap_mm = 2.5") == 1 and "gap_mm = 1.0" in text  # segment B untouched
    assert set_key(preset_text(), "", "name", '"x"').count('name = "x"') == 1
    assert robot.segments[1].gap == pytest.approx(1.0 * MM)
