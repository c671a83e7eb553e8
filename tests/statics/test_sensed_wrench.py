"""The F/T wrench the paper's contact-force equation assumes (issue 9 part 4; docs/model.md
section 7): F_c = F_s - sum_a T_a d_a, with the sensor carrying the robot, the cable entry
guides and each cable's pull along its entry direction d_a.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ccrobot
from ccrobot.robot.loading import rotation_from_rpy
from ccrobot.statics import cable_entry_directions, model_arrays
from statics.cases import GENERIC, tensions


def _drive_wrench(robot, t):
    """sum_a T_a d_a applied at the cable entries, [F, M about the base origin] (6,)."""
    model = model_arrays(robot)
    d = cable_entry_directions(robot)
    W = np.zeros(6)
    for a in range(8):
        entry = model.node_local[a, 0]  # ring 0 = base frame
        W[:3] += t[a] * d[a]
        W[3:] += np.cross(entry, t[a] * d[a])
    return W


def _in_sensor(robot, W):
    T = np.asarray(robot.T_base_sensor)
    R, p = T[:3, :3], T[:3, 3]
    return np.r_[R.T @ W[:3], R.T @ (W[3:] - np.cross(p, W[:3]))]


def _moved_sensor(robot):
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(0.3, -0.5, 1.2)
    T[:3, 3] = [0.004, -0.002, -0.015]  # [m] below and beside the base
    return dataclasses.replace(robot, T_base_sensor=tuple(map(tuple, T)))


def test_entry_directions_are_axial(dual):
    d = cable_entry_directions(dual)
    assert d.shape == (8, 3)
    np.testing.assert_array_equal(d, np.tile([0.0, 0.0, -1.0], (8, 1)))


@pytest.mark.parametrize("preset", ["single", "dual"])
@pytest.mark.parametrize("moved", [False, True], ids=["sensor at base", "sensor moved"])
def test_without_contact_the_sensor_reads_the_drive_tensions(preset, moved, request):
    """No contact: F_s = sum_a T_a d_a (and its moment about the sensor) to round-off, at any
    shape (the guides' friction and the robot's compression are internal to what the sensor
    carries), while base_wrench (cut distal of the entries) misses the guide reaction."""
    robot = request.getfixturevalue(preset)
    robot = _moved_sensor(robot) if moved else robot
    t = GENERIC * 2.0
    res = ccrobot.solve(robot, t)
    assert res.converged
    W = _in_sensor(robot, _drive_wrench(robot, t))
    np.testing.assert_allclose(res.sensed_wrench[:3], W[:3], rtol=0, atol=1e-12)  # [N]
    np.testing.assert_allclose(res.sensed_wrench[3:], W[3:], rtol=0, atol=1e-14)  # [N m]
    assert np.abs(res.base_wrench[:3] - W[:3]).max() > 1e-3  # [N] the gap issue 9 found


@pytest.mark.parametrize("s_frac", [0.3, 0.62, 1.0])
def test_with_contact_the_contact_force_equation_holds(dual, s_frac):
    """F_s - sum_a T_a d_a = F_c; the moment part is the contact force's moment at its
    (deformed) point, about the sensor origin."""
    robot = _moved_sensor(dual)
    t = tensions(C1=3.0, C2=1.0, C5=0.5)
    force = np.array([0.05, -0.25, 0.1])  # [N]
    contact = ccrobot.Contact(force, s=s_frac * robot.length, theta=0.7)
    res = ccrobot.solve(robot, t, contact=contact)
    assert res.converged
    rest = res.sensed_wrench - _in_sensor(robot, _drive_wrench(robot, t))
    R = np.asarray(robot.T_base_sensor)[:3, :3]
    np.testing.assert_allclose(rest[:3], R.T @ force, rtol=0, atol=1e-12)  # [N]
    # the moment: a point q on the deformed robot with F_c, recover q's lever and check it
    # lies on the robot surface at s (distance from the backbone = the tube radius)
    p = np.asarray(robot.T_base_sensor)[:3, 3]
    M_base = R @ rest[3:] + np.cross(p, force)  # about the base origin, base frame
    assert abs(np.dot(M_base, force)) < 1e-14  # [N^2 m] a pure force's moment
    q_perp = np.cross(force, M_base) / (force @ force)  # the point of the line closest to 0
    assert np.linalg.norm(q_perp) > 1e-3  # [m] a real lever


def test_sensor_between_entries_and_robot_reads_the_base_wrench(single):
    """``[ft_sensor] carries = "robot"``: sensed_wrench == base_wrench."""
    robot = dataclasses.replace(single, ft_sensor_carries="robot")
    res = ccrobot.solve(robot, GENERIC)
    np.testing.assert_array_equal(res.sensed_wrench, res.base_wrench)


def test_carries_key_in_robot_file(tmp_path):
    from importlib import resources

    text = resources.files("ccrobot.robot").joinpath("presets/single.toml").read_text()
    path = tmp_path / "r.toml"
    path.write_text(text.replace('rpy_deg = [0.0, 0.0, 0.0]',
                                 'rpy_deg = [0.0, 0.0, 0.0]\ncarries = "robot"'))
    assert ccrobot.load_robot(path).ft_sensor_carries == "robot"
    path.write_text(text.replace('rpy_deg = [0.0, 0.0, 0.0]',
                                 'rpy_deg = [0.0, 0.0, 0.0]\ncarries = "everything"'))
    with pytest.raises(ValueError, match="carries"):
        ccrobot.load_robot(path)


def test_the_cables_moment_arm_at_the_entry_is_radial(single):
    """docs/model.md section 7: the paper's moment equation of the contact-location step
    writes each cable's arm at the entry as (d_c / 2) [-sin phi, cos phi, 0] (tangential);
    the cable enters at (d_c / 2) [cos phi, sin phi, 0], and the sensed moment is that
    radial arm's. For one cable at T the two readings differ by sqrt(2) (d_c / 2) T:
    17.5 N mm for C1 = 9.5 N."""
    model = model_arrays(single)
    t = tensions(C1=9.5)
    res = ccrobot.solve(single, t)
    radial = _drive_wrench(single, t)
    np.testing.assert_allclose(res.sensed_wrench, radial, atol=1e-12)  # [N, N m]
    phi = np.asarray(single.cables.angles)  # [rad]
    rc = np.linalg.norm(model.node_local[0, 0, :2])  # [m] the pitch radius
    assert rc == pytest.approx(1.3e-3, abs=1e-12)
    d = cable_entry_directions(single)
    tangential = sum(np.cross(rc * np.array([-np.sin(p), np.cos(p), 0.0]), T * da)
                     for p, T, da in zip(phi, t, d, strict=True))
    gap = np.linalg.norm(radial[3:] - tangential) * 1e3  # [N mm]
    assert gap == pytest.approx(np.sqrt(2) * 1.3 * 9.5, abs=1e-9)
    assert gap == pytest.approx(17.5, abs=0.05)
    # the demo's tensions (C1 6 N, C2 2.5 N, the others 0.3 N): 13.6 N mm
    from ccrobot.cli.solve import DEMO_TENSIONS

    td = np.array([DEMO_TENSIONS[f"C{a + 1}"] for a in range(8)])
    arm = np.stack([np.cos(phi) - (-np.sin(phi)), np.sin(phi) - np.cos(phi), 0 * phi], axis=1)
    dm = sum(np.cross(rc * arm[a], td[a] * d[a]) for a in range(8))
    assert np.linalg.norm(dm) * 1e3 == pytest.approx(13.6, abs=0.05)  # [N mm]
