"""Robot descriptions and TOML robot files: presets, designer units -> SI, the cable channel
layout of model.md section 1, and clear errors for malformed files."""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import ccrobot
from ccrobot.robot import PRESETS, Cables, Material, Segment
from ccrobot.statics import model_arrays

MM = 1e-3


def preset_text(name):
    return resources.files("ccrobot.robot").joinpath(f"presets/{name}.toml").read_text()


def write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def without_table(text, header):
    """``text`` with the table ``[header]`` and its keys removed."""
    out, skipping = [], False
    for line in text.splitlines():
        if line.strip().startswith("["):
            skipping = line.strip() == f"[{header}]"
        if not skipping:
            out.append(line)
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------
# Presets and unit conversion
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "n_beams", "length_mm", "model"),
    [
        ("single", 12, 20.1, "superelastic"),
        ("single-linear", 12, 20.1, "linear"),
        ("dual", 24, 40.3, "superelastic"),
        ("dual-linear", 24, 40.3, "linear"),
    ],
)
def test_presets_load_with_their_size(name, n_beams, length_mm, model):
    robot = ccrobot.load_robot(name)
    assert robot.name == name
    assert robot.n_beams == n_beams
    assert robot.length == pytest.approx(length_mm * MM, rel=1e-14)  # [m]
    assert model_arrays(robot).length == pytest.approx(length_mm * MM, rel=1e-14)  # [m]
    assert robot.material.model == model
    assert set(PRESETS) == {"single", "dual", "single-linear", "dual-linear"}


def test_designer_units_are_converted_to_si_once():
    robot = ccrobot.load_robot("dual")
    A, B = robot.segments
    assert A.beam_height == pytest.approx(7e-4, rel=1e-15)  # 0.7 mm -> m
    assert A.beam_thickness == pytest.approx(6e-4, rel=1e-15)  # 0.6 mm
    assert B.beam_thickness == pytest.approx(4e-4, rel=1e-15)  # 0.4 mm
    assert A.ring_length == pytest.approx(9e-4, rel=1e-15)  # 0.9 mm
    assert B.gap == pytest.approx(1e-3, rel=1e-15)  # s_e1 = 1.0 mm
    assert A.twist == 0.0 and B.twist == pytest.approx(-math.pi / 4, rel=1e-15)  # -45 deg
    assert A.root_length == pytest.approx(2.1e-4, rel=1e-15)  # 0.21 mm (FE, model.md 6)
    assert B.root_length == pytest.approx(1.5e-4, rel=1e-15)  # 0.15 mm
    assert A.beam_depth == B.beam_depth == pytest.approx(2.26e-4, rel=1e-15)  # 0.226 mm (fit)
    assert robot.material.strain_limit == 0.08  # dimensionless in the file: no conversion
    assert robot.material.E == pytest.approx(4.705e10, rel=1e-15)  # 47.05 GPa -> Pa
    assert robot.material.E_m == pytest.approx(3.764e9, rel=1e-15)  # 3.764 GPa -> Pa
    assert robot.outer_diameter == pytest.approx(3.5e-3, rel=1e-15)  # [m]
    assert robot.tip_cap_length == pytest.approx(9e-4, rel=1e-15)  # [m]
    cab = robot.cables
    assert cab.pitch_radius == pytest.approx(1.3e-3, rel=1e-15)  # d_c = 2.6 mm -> radius
    assert cab.channel_bottom == pytest.approx(1.5e-4, rel=1e-15)  # d_1 = 0.15 mm
    assert cab.channel_height == pytest.approx(6e-4, rel=1e-15)  # D_c = 0.6 mm
    np.testing.assert_allclose(cab.angles, np.arange(8) * math.pi / 4, rtol=1e-15)  # [rad]
    assert cab.mu == 0.23
    assert cab.end_segment == (0, 1, 0, 1, 0, 1, 0, 1)  # 1-based in the file
    np.testing.assert_array_equal(robot.T_base_sensor, np.eye(4))


def test_ft_sensor_pose_is_converted(tmp_path):
    text = preset_text("single-linear").replace(
        "position_mm = [0.0, 0.0, 0.0]\nrpy_deg = [0.0, 0.0, 0.0]",
        "position_mm = [1.0, -2.0, -30.0]\nrpy_deg = [0.0, 0.0, 90.0]",
    )
    robot = ccrobot.load_robot(write(tmp_path, text))
    T = np.asarray(robot.T_base_sensor)
    np.testing.assert_allclose(T[:3, 3], [1e-3, -2e-3, -30e-3], rtol=1e-15)  # [m]
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize("name", ["single", "dual"])
def test_a_preset_written_to_a_file_loads_identically(tmp_path, name):
    from_file = ccrobot.load_robot(write(tmp_path, preset_text(name)))
    from_preset = ccrobot.load_robot(name)
    for field in ("segments", "cables", "material", "outer_diameter", "tip_cap_length", "name"):
        assert getattr(from_file, field) == getattr(from_preset, field)


# --------------------------------------------------------------------------------------
# Cable channel layout (model.md section 1)
# --------------------------------------------------------------------------------------


def expected_rings(channel_rings, anchor):
    """Base entry (ring 0), bottom and top node of each channel ring, anchor."""
    return [0] + [k for k in channel_rings for _ in (0, 1)] + [anchor]


def test_single_cable_channels():
    """C1, C3, C5, C7 in rings 0, 2, ..., 10; C2, C4, C6, C8 in rings 1, 3, ..., 11; all
    anchored in ring 12."""
    model = model_arrays(ccrobot.load_robot("single"))
    for a in range(8):
        channels = range(0, 11, 2) if a % 2 == 0 else range(1, 12, 2)
        rings = expected_rings(channels, 12)
        assert model.n_nodes[a] == len(rings)
        np.testing.assert_array_equal(model.node_ring[a, : len(rings)], rings)
        np.testing.assert_array_equal(model.node_ring[a, len(rings) :], -1)


def test_dual_cable_channels():
    """Segment-A cables end in ring 12; segment-B cables use rings 1, ..., 11 of A, no
    channel in the transition ring 12, then 13, 15, ..., 23, and are anchored in ring 24."""
    model = model_arrays(ccrobot.load_robot("dual"))
    for a in range(8):
        if a % 2 == 0:
            rings = expected_rings(range(0, 11, 2), 12)
        else:
            rings = expected_rings([*range(1, 12, 2), *range(13, 24, 2)], 24)
        assert model.n_nodes[a] == len(rings)
        np.testing.assert_array_equal(model.node_ring[a, : len(rings)], rings)
        assert 12 not in model.node_ring[a, 1:-1] or a % 2 == 0


def test_cable_nodes_sit_at_the_channel_points():
    """Entry on the base plane, channel bottom 0.15 mm and top 0.75 mm into each ring,
    anchor at the channel bottom, all on the 1.3 mm pitch circle at the cable's material
    angle (local angle phi + 45 deg in segment B's twisted rings; ring 12 is untwisted)."""
    robot = ccrobot.load_robot("dual")
    model = model_arrays(robot)
    assert model.ring_frame_twist[12] == 0.0
    assert model.ring_frame_twist[13] == pytest.approx(-math.pi / 4, rel=1e-15)
    assert model.ring_length[12] == pytest.approx(1.9e-3, rel=1e-15)  # gap + ring [m]
    for a in range(8):
        n = model.n_nodes[a]
        local = model.node_local[a, :n]
        z = local[:, 2]
        assert z[0] == 0.0
        np.testing.assert_allclose(z[1:-1:2], 0.15e-3, rtol=1e-14)  # [m] channel bottoms
        np.testing.assert_allclose(z[2:-1:2], 0.75e-3, rtol=1e-14)  # [m] channel tops
        assert z[-1] == pytest.approx(0.15e-3, rel=1e-14)  # [m] anchor
        np.testing.assert_allclose(np.hypot(local[:, 0], local[:, 1]), 1.3e-3, rtol=1e-14)
        phi = robot.cables.angles[a]
        local_angle = phi - model.ring_frame_twist[model.node_ring[a, :n]]
        np.testing.assert_allclose(local[:, 0], 1.3e-3 * np.cos(local_angle), atol=1e-18)
        np.testing.assert_allclose(local[:, 1], 1.3e-3 * np.sin(local_angle), atol=1e-18)


def test_straight_cable_lengths_are_the_routing_lengths():
    """Straight robot: every cable runs axially from z = 0 to its anchor, 0.15 mm into its
    end ring: 19.2 mm + 0.15 mm (single); segment-B cables of the dual robot 39.4 + 0.15."""
    for name, lengths in (("single", [19.35e-3] * 8), ("dual", [19.35e-3, 39.55e-3] * 4)):
        model = model_arrays(ccrobot.load_robot(name))
        np.testing.assert_allclose(model.straight_lengths, lengths, rtol=1e-13)  # [m]


# --------------------------------------------------------------------------------------
# Malformed files
# --------------------------------------------------------------------------------------

BASE = preset_text("single-linear")

MALFORMED = {
    "missing table": (without_table(BASE, "material"), r"missing table \[material\]"),
    "missing key": (
        BASE.replace("pitch_diameter_mm = 2.6\n", ""),
        r"\[cables\]: missing key 'pitch_diameter_mm'",
    ),
    "unknown key": (
        BASE.replace("nu = 0.30", "nu = 0.30\ncolour = 'blue'"),
        r"\[material\]: unknown key\(s\) \['colour'\]",
    ),
    "unknown top-level key": (
        BASE.replace("outer_diameter_mm", "outer_diam_mm"),
        r"unknown key\(s\) \['outer_diam_mm'\]",
    ),
    "wrong type": (
        BASE.replace("E_GPa = 47.05", "E_GPa = '47.05'"),
        r"\[material\]\.E_GPa = '47\.05': must be a finite number",
    ),
    "n_beams not integer": (
        BASE.replace("n_beams = 12", "n_beams = 12.0"),
        r"n_beams = 12\.0: must be an integer",
    ),
    "mismatched list length": (
        BASE.replace(
            "channel_parity = [0, 1, 0, 1, 0, 1, 0, 1]", "channel_parity = [0, 1, 0, 1, 0, 1, 0]"
        ),
        r"\[cables\]\.channel_parity = .*must be a list of 8",
    ),
    "seven angles": (
        BASE.replace(
            "angles_deg = [0, 45, 90, 135, 180, 225, 270, 315]",
            "angles_deg = [0, 45, 90, 135, 180, 225, 270]",
        ),
        r"angles_deg = .*must be a list of 8",
    ),
    "no segment": (BASE.split("[[segment]]")[0], r"at least one \[\[segment\]\]"),
    "bad ft_sensor": (
        BASE.replace("rpy_deg = [0.0, 0.0, 0.0]", "rpy_deg = [0.0, 0.0]"),
        r"\[ft_sensor\]\.rpy_deg = .*list of 3 numbers",
    ),
    "invalid syntax": (BASE.replace("nu = 0.30", "nu = = 0.30"), r"not valid TOML.*line"),
    # validated in the dataclasses: these name the SI field
    "negative length": (
        BASE.replace("beam_height_mm = 0.7", "beam_height_mm = -0.7"),
        r"\[\[segment\]\] #1\.beam_height_mm = -0\.7: must be > 0",
    ),
    "negative mu": (
        BASE.replace("mu = 0.23", "mu = -0.1"),
        r"\[cables\]\.mu = -0\.1: must be >= 0",
    ),
    "bad material model": (
        BASE.replace('model = "linear"', 'model = "plastic"'),
        r"material\.model = 'plastic'",
    ),
    "superelastic without onset": (
        BASE.replace('model = "linear"', 'model = "superelastic"\nE_m_GPa = 3.0'),
        r"material\.eps_onset",
    ),
    # impossible robots: geometry against the tube, strict types, angles within a turn
    "web depth beyond the tube": (
        BASE.replace("beam_depth_mm = 0.7", "beam_depth_mm = 5.0"),
        r"beam_depth = 0\.005 m: must be < outer_diameter = 0\.0035 m",
    ),
    "beam thickness beyond the tube": (
        BASE.replace("beam_thickness_mm = 0.6", "beam_thickness_mm = 5.0"),
        r"beam_thickness = 0\.005 m: must be < outer_diameter = 0\.0035 m",
    ),
    "true as an angle": (
        BASE.replace("angles_deg = [0, 45,", "angles_deg = [true, 45,"),
        r"\[cables\]\.angles_deg\[0\] = True: must be a number in \[-360, 360\]",
    ),
    "an angle of 1e300 deg": (
        BASE.replace("angles_deg = [0, 45,", "angles_deg = [1e300, 45,"),
        r"angles_deg\[0\] = 1e\+300: must be a number in \[-360, 360\]",
    ),
    "a twist of 1e300 deg": (
        BASE.replace("twist_deg = 0.0", "twist_deg = 1e300"),
        r"twist_deg = 1e\+300: must lie in \[-360, 360\] deg",
    ),
    "a nested list as an angle": (
        BASE.replace("angles_deg = [0, 45,", "angles_deg = [[0], 45,"),
        r"angles_deg\[0\] = \[0\]: must be a number",
    ),
    "true as a parity": (
        BASE.replace("channel_parity = [0, 1,", "channel_parity = [0, true,"),
        r"channel_parity\[1\] = True: must be 0 or 1",
    ),
    "true as an rpy angle": (
        BASE.replace("rpy_deg = [0.0, 0.0, 0.0]", "rpy_deg = [0.0, true, 0.0]"),
        r"\[ft_sensor\]\.rpy_deg\[1\] = True: must be a number",
    ),
    "5000-deep array": (
        BASE.replace("nu = 0.30", "nu = 0.30\nE_m_GPa = " + "[" * 5000 + "]" * 5000),
        r"nested too deeply",
    ),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_robot_files_raise_value_error_naming_the_key(tmp_path, case):
    text, match = MALFORMED[case]
    with pytest.raises(ValueError, match=match):
        ccrobot.load_robot(write(tmp_path, text))


@pytest.mark.parametrize(
    ("old", "new", "key", "value"),
    [
        ("beam_height_mm = 0.7", "beam_height_mm = -0.7", "beam_height_mm", "-0.7"),
        (
            "end_segment = [1, 1, 1, 1, 1, 1, 1, 1]",
            "end_segment = [1, 1, 1, 1, 1, 1, 1, 3]",
            "end_segment",
            "3",
        ),
    ],
)
def test_dataclass_errors_name_the_file_key_and_its_value(tmp_path, old, new, key, value):
    path = write(tmp_path, BASE.replace(old, new))
    with pytest.raises(ValueError) as info:
        ccrobot.load_robot(path)
    message = str(info.value)
    assert key in message and value in message and str(path) in message


def test_missing_file_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        ccrobot.load_robot(tmp_path / "nope.toml")
    with pytest.raises(FileNotFoundError, match="not a preset"):
        ccrobot.load_robot("singel")


# --------------------------------------------------------------------------------------
# Dataclass validation (SI)
# --------------------------------------------------------------------------------------


def test_description_dataclasses_validate_their_fields():
    robot = ccrobot.load_robot("single")
    seg = robot.segments[0]
    with pytest.raises(ValueError, match=r"n_beams = 0"):
        dataclasses.replace(seg, n_beams=0)
    with pytest.raises(ValueError, match=r"beam_depth = nan"):
        dataclasses.replace(seg, beam_depth=math.nan)
    with pytest.raises(ValueError, match=r"E_m = .*must be below material\.E"):
        Material(model="superelastic", E=40e9, E_m=50e9, eps_onset=0.01)
    with pytest.raises(ValueError, match=r"material\.nu"):
        Material(nu=0.5)
    with pytest.raises(ValueError, match=r"cables\.angles has 7 entries"):
        dataclasses.replace(robot.cables, angles=robot.cables.angles[:7])
    with pytest.raises(ValueError, match=r"channel_parity\[2\] = 2"):
        dataclasses.replace(robot.cables, channel_parity=(0, 1, 2, 1, 0, 1, 0, 1))
    with pytest.raises(ValueError, match=r"pitch_radius .*inside the tube"):
        dataclasses.replace(robot, cables=dataclasses.replace(robot.cables, pitch_radius=2e-3))
    with pytest.raises(ValueError, match=r"does not fit in segment\[A\]\.ring_length"):
        dataclasses.replace(robot, segments=(dataclasses.replace(seg, ring_length=5e-4),))
    with pytest.raises(ValueError, match=r"T_base_sensor is not a rigid transform"):
        dataclasses.replace(robot, T_base_sensor=tuple(map(tuple, 2 * np.eye(4))))
    with pytest.raises(ValueError, match=r"segments is empty"):
        dataclasses.replace(robot, segments=())
    assert isinstance(seg, Segment) and isinstance(robot.cables, Cables)


def test_robot_hash_is_the_value_hash_and_cached():
    """A Robot keys ccrobot.solve's Solver cache: equal descriptions hash equal, a changed
    one differently, and the hash is computed once."""
    import dataclasses

    robot = ccrobot.load_robot("dual")
    copy = dataclasses.replace(robot)
    assert copy == robot and hash(copy) == hash(robot)
    other = dataclasses.replace(robot, tip_cap_length=robot.tip_cap_length + 1e-4)
    assert other != robot and hash(other) != hash(robot)
    assert robot.__dict__["_hash"] == hash(robot)


# --------------------------------------------------------------------------------------
# Bounded resources: file size, beam count, what is not a regular UTF-8 file
# --------------------------------------------------------------------------------------


def test_a_robot_file_over_the_size_cap_is_refused_naming_file_and_cap(tmp_path):
    from ccrobot.robot.loading import MAX_FILE_BYTES

    path = write(tmp_path, BASE + "#" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ValueError) as info:
        ccrobot.load_robot(path)
    message = str(info.value)
    assert str(path) in message and str(MAX_FILE_BYTES) in message and "at most" in message


def test_a_robot_file_over_the_beam_cap_is_refused_naming_key_and_cap(tmp_path):
    from ccrobot.robot.loading import MAX_BEAMS

    path = write(tmp_path, BASE.replace("n_beams = 12", f"n_beams = {MAX_BEAMS + 1}"))
    with pytest.raises(ValueError) as info:
        ccrobot.load_robot(path)
    message = str(info.value)
    assert str(path) in message and "n_beams" in message and str(MAX_BEAMS) in message
    assert f"{MAX_BEAMS + 1} beams" in message


def test_many_segment_tables_are_refused_before_any_is_built(tmp_path):
    from ccrobot.robot.loading import MAX_BEAMS

    head, seg = BASE.split("[[segment]]", 1)
    path = write(tmp_path, head + ("[[segment]]" + seg) * 90)  # 90 x 12 beams > 1000
    with pytest.raises(ValueError, match=rf"\[\[segment\]\] #84\.n_beams = 12.*1008 beams.*"
                                         rf"at most {MAX_BEAMS}"):
        ccrobot.load_robot(path)
    path = write(tmp_path, head + "[[segment]]\n" * (MAX_BEAMS + 1))
    with pytest.raises(ValueError, match=rf"{MAX_BEAMS + 1} \[\[segment\]\] tables"):
        ccrobot.load_robot(path)


def test_a_preset_sized_robot_still_loads_under_the_caps(tmp_path):
    head, seg = BASE.split("[[segment]]", 1)
    robot = ccrobot.load_robot(write(tmp_path, head + ("[[segment]]" + seg) * 2))
    assert robot.n_beams == 24


def test_a_folder_or_device_is_refused_before_reading(tmp_path):
    # the messages of ccrobot.files.check_regular_file, which every CLI input file gets too
    with pytest.raises(ValueError, match=rf"robot file '{tmp_path}' is a folder, not a file"):
        ccrobot.load_robot(tmp_path)
    if Path("/dev/zero").exists():
        with pytest.raises(ValueError, match=r"robot file '/dev/zero' is not a regular file"):
            ccrobot.load_robot("/dev/zero")


def test_a_binary_robot_file_names_the_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_bytes(b"name = \"x\"\n\xff\xfe\x00binary")
    with pytest.raises(ValueError, match=r"robot\.toml: not a UTF-8 text file \(byte 11\)"):
        ccrobot.load_robot(path)


def test_long_list_values_are_cut_in_messages(tmp_path):
    long = "[" + ", ".join(["1.0"] * 5000) + "]"
    text = BASE.replace(
        BASE[BASE.index("angles_deg"):BASE.index("\n", BASE.index("angles_deg"))],
        f"angles_deg = {long}")
    path = write(tmp_path, text)
    with pytest.raises(ValueError) as info:
        ccrobot.load_robot(path)
    message = str(info.value)
    assert "angles_deg" in message and "must be a list of 8 entries" in message
    assert "(cut, 5000 entries)" in message and len(message) < 400


def test_a_byte_order_mark_is_accepted(tmp_path):
    """Windows editors write a UTF-8 BOM; the file is the same robot."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert ccrobot.load_robot(path) == ccrobot.load_robot(write(tmp_path, BASE))


def test_description_angles_and_types_are_strict():
    from dataclasses import replace

    robot = ccrobot.load_robot("dual")
    seg = robot.segments[0]
    with pytest.raises(ValueError, match=r"segment\[A\]\.twist = 1e\+300 rad: must be a number in"):
        replace(seg, twist=1e300)
    with pytest.raises(ValueError, match=r"twist = True rad"):
        replace(seg, twist=True)
    with pytest.raises(ValueError, match=r"cables\.channel_parity\[0\] = True"):
        replace(robot.cables, channel_parity=(True, 1, 0, 1, 0, 1, 0, 1))
    with pytest.raises(ValueError, match=r"beam_thickness_factors\[0\] = True"):
        replace(seg, beam_thickness_factors=(True,) + (1.0,) * 11)
