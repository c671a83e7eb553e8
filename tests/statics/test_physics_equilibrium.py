"""Physics of the whole-robot static model, part 2: symmetries, bending direction, friction
direction, global and cut-section equilibrium, superelastic vs linear, beam thickness factors.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ccrobot
from ccrobot.robot.description import Material
from ccrobot.statics import (
    model_arrays,
)
from statics.cases import (
    GENERIC,
    MIRROR_X,
    MIRROR_Y,
    PITCH,
    ROTATE_180,
    beam_tip_point,
    bending_frames,
    cable_node_loads,
    contact_point,
    ring_frame,
    tensions,
    tip_bending_angle,
    with_mu,
    wrench_about,
)

# --------------------------------------------------------------------------------------
# 4. Symmetries
# --------------------------------------------------------------------------------------




@pytest.mark.parametrize("t", [tensions(C1=5.0), GENERIC], ids=["C1", "generic"])
def test_single_is_mirror_symmetric_in_x(single, t):
    """phi -> pi - phi maps C1 <-> C5 (and C2 <-> C4, C6 <-> C8); both bending planes map
    to themselves: the tip is mirrored, x -> -x."""
    a = ccrobot.solve(single, t)
    b = ccrobot.solve(single, t[MIRROR_X])
    M = np.diag([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(b.tip_position, M @ a.tip_position, atol=1e-12)  # [m]
    np.testing.assert_allclose(b.tip_pose[:3, :3], M @ a.tip_pose[:3, :3] @ M, atol=1e-12)
    np.testing.assert_allclose(
        b.base_wrench, [-1, 1, 1, 1, -1, -1] * a.base_wrench, atol=1e-12
    )  # [N, N m] a mirror flips the axial vector M
    assert abs(a.tip_position[0]) > 1e-4  # [m] not trivially zero


@pytest.mark.parametrize("t", [tensions(C3=5.0), GENERIC], ids=["C3", "generic"])
def test_single_is_mirror_symmetric_in_y(single, t):
    """phi -> -phi maps C3 <-> C7 (and C2 <-> C8, C4 <-> C6): tip y -> -y."""
    a = ccrobot.solve(single, t)
    b = ccrobot.solve(single, t[MIRROR_Y])
    M = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(b.tip_position, M @ a.tip_position, atol=1e-12)  # [m]
    np.testing.assert_allclose(b.tip_pose[:3, :3], M @ a.tip_pose[:3, :3] @ M, atol=1e-12)
    assert abs(a.tip_position[1]) > 1e-5  # [m]


@pytest.mark.parametrize(
    "t", [tensions(C1=4.0), tensions(C2=3.0), GENERIC], ids=["C1", "C2", "generic"]
)
def test_dual_is_symmetric_under_rotation_by_180_deg(dual, t):
    """The dual robot's bending planes are 0/90 deg (A) and -45/45 deg (B): the mirrors of
    the single robot map B's odd-beam plane onto its even-beam plane, so the only
    symmetry left is the rotation by pi about z, C_a -> C_(a+4): tip (x, y) -> (-x, -y)."""
    a = ccrobot.solve(dual, t)
    b = ccrobot.solve(dual, t[ROTATE_180])
    assert a.converged and b.converged
    R = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(b.tip_position, R @ a.tip_position, atol=1e-12)  # [m]
    np.testing.assert_allclose(b.tip_pose[:3, :3], R @ a.tip_pose[:3, :3] @ R, atol=1e-12)
    np.testing.assert_allclose(b.state, a.state * [-1, 1, -1], atol=1e-12)  # [m, m, rad]


def test_dual_has_no_mirror_symmetry_for_segment_b_cables(dual):
    """Evidence that the rotation is the only symmetry: in B's -45 deg frame C2 lies on the
    even-beam axis and C4 on the odd-beam axis, so the x-mirror image of C2 is not C4."""
    a = ccrobot.solve(dual, tensions(C2=3.0))
    b = ccrobot.solve(dual, tensions(C4=3.0))
    mirrored = np.diag([-1.0, 1.0, 1.0]) @ a.tip_position
    assert np.linalg.norm(b.tip_position - mirrored) > 1e-5  # [m]


def test_c3_is_not_the_90_deg_image_of_c1_but_the_same_arc_one_pitch_later(single):
    """Rotation by 90 deg maps C1 to C3 but the x-z beams (odd) onto the y-z beams (even),
    which sit one beam pitch (1.6 mm) further from the base: no exact symmetry. What holds:
    C3 bends only the even beams, exactly in the y-z plane; with mu = 0 each bends by the
    same angle as C1's odd beams up to the beam model's end asymmetry; and the tip lateral
    offsets differ by about (total bend) x (pitch)."""
    robot = with_mu(single, 0.0)
    a = ccrobot.solve(robot, tensions(C1=3.0), tol=1e-13)
    b = ccrobot.solve(robot, tensions(C3=3.0), tol=1e-13)
    assert abs(b.tip_position[0]) < 1e-15  # [m] planar in y-z
    assert np.abs(b.state[0::2, 2]).max() < 1e-15  # [rad] odd beams straight
    np.testing.assert_allclose(b.state[1::2, 2], a.state[0::2, 2], rtol=1e-5)  # [rad]
    total = tip_bending_angle(a)
    assert tip_bending_angle(b) == pytest.approx(total, rel=1e-5)  # [rad]
    # small-angle kinematics: each bending beam moved one pitch closer to the tip
    shift = a.tip_position[0] - b.tip_position[1]
    assert shift == pytest.approx(total * PITCH, rel=0.02)  # [m]
    assert shift > 1e-5  # [m] so the 90 deg image is off by tens of micrometres


# --------------------------------------------------------------------------------------
# 5. A cable bends the robot toward itself
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("a", range(8), ids=[f"C{a + 1}" for a in range(8)])
def test_each_cable_bends_the_single_robot_toward_itself(single, a):
    phi = single.cables.angles[a]
    res = ccrobot.solve(single, np.eye(8)[a] * 3.0)
    lateral = res.tip_position[:2]
    toward = lateral @ [math.cos(phi), math.sin(phi)]
    assert toward > 0.9 * np.linalg.norm(lateral)  # within 26 deg of the cable's side
    assert toward > 1e-4  # [m]


@pytest.mark.parametrize("a", range(8), ids=[f"C{a + 1}" for a in range(8)])
def test_each_cable_bends_its_dual_segment_toward_itself(dual, a):
    """Segment-A cables (C1, C3, C5, C7): the whole robot's tip moves toward the cable;
    segment-B cables: B's end, seen from B's base ring (ring 12, untwisted), moves toward
    the cable's material angle."""
    phi = dual.cables.angles[a]
    res = ccrobot.solve(dual, np.eye(8)[a] * 2.0)
    assert res.converged
    direction = np.array([math.cos(phi), math.sin(phi)])
    if dual.cables.end_segment[a] == 0:
        lateral = res.tip_position[:2]
        np.testing.assert_allclose(
            res.state[12:], model_arrays(dual).straight_state[12:], atol=1e-18
        )  # [m, rad] segment B carries no load
    else:
        in_b = np.linalg.inv(ring_frame(res, 12)) @ res.tip_pose
        lateral = in_b[:2, 3]
    assert lateral @ direction > 0.9 * np.linalg.norm(lateral)
    assert lateral @ direction > 1e-4  # [m]


# --------------------------------------------------------------------------------------
# 6. Loading vs unloading
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_unloading_bends_more_than_loading_with_friction(preset, request):
    robot = request.getfixturevalue(preset)
    t = tensions(C1=4.0, C2=1.0)
    load = ccrobot.solve(robot, t)
    unload = ccrobot.solve(robot, t, unloading=True)
    assert tip_bending_angle(unload) > tip_bending_angle(load) + 1e-3  # [rad]
    assert (
        np.linalg.norm(unload.tip_position[:2]) > np.linalg.norm(load.tip_position[:2]) + 1e-5
    )  # [m]


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_loading_and_unloading_agree_without_friction(preset, request):
    robot = with_mu(request.getfixturevalue(preset), 0.0)
    t = tensions(C1=4.0, C2=1.0)
    load = ccrobot.solve(robot, t)
    unload = ccrobot.solve(robot, t, unloading=True)
    np.testing.assert_array_equal(unload.tip_pose, load.tip_pose)  # exact: exp(0) = 1
    np.testing.assert_array_equal(unload.state, load.state)


# --------------------------------------------------------------------------------------
# 7. Global equilibrium, F/T sensor frame; 8. cut-section consistency
# --------------------------------------------------------------------------------------


def loaded_case(robot):
    """A converged 3D case with cables, a surface contact on ring 6 and a tip force."""
    model = model_arrays(robot)
    s = model.ring_start[6] + 0.45e-3  # middle of ring 6 [m]
    contact = ccrobot.Contact([0.08, -0.05, 0.02], s=s, theta=0.7)
    tip_force = np.array([-0.02, 0.03, -0.04])
    res = ccrobot.solve(robot, GENERIC * 1.5, contact=contact, tip_force=tip_force)
    assert res.converged
    r_c = robot.outer_diameter / 2
    ang = 0.7 - model.ring_frame_twist[6]
    ext = [
        (
            6,
            contact_point(res, model, 6, [r_c * math.cos(ang), r_c * math.sin(ang), 0.45e-3]),
            np.asarray(contact.force),
        ),
        (robot.n_beams, res.tip_position, tip_force),
    ]
    return res, model, ext


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_base_wrench_balances_every_applied_load(preset, request):
    """Sum of the forces the cables exert on the structure at every node (base entries
    excluded) plus the contact and tip forces, moments about the base origin, equals the
    wrench the robot exerts on its base (identity sensor frame)."""
    robot = request.getfixturevalue(preset)
    res, model, ext = loaded_case(robot)
    loads = cable_node_loads(res, model) + ext
    W = wrench_about(loads, np.zeros(3))
    scale = GENERIC.sum() * 1.5  # [N] total tension: the size of the cancelling terms
    np.testing.assert_allclose(res.base_wrench[:3], W[:3], rtol=0, atol=1e-12 * scale)  # [N]
    np.testing.assert_allclose(
        res.base_wrench[3:], W[3:], rtol=0, atol=1e-12 * scale * robot.length
    )  # [N m]
    assert np.linalg.norm(W[3:]) > 1e-4  # [N m] a real moment


def test_base_wrench_is_reported_in_the_sensor_frame(single):
    """With the F/T frame at p, rotated by R: F_s = R^T F, M_s = R^T (M - p x F); the shape
    does not change."""
    from ccrobot.robot.loading import rotation_from_rpy

    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(0.3, -0.5, 1.2)
    T[:3, 3] = [0.004, -0.002, -0.015]  # [m] sensor below and beside the base
    moved = dataclasses.replace(single, T_base_sensor=tuple(map(tuple, T)))
    res0, _, _ = loaded_case(single)
    res1, _, _ = loaded_case(moved)
    np.testing.assert_array_equal(res1.tip_pose, res0.tip_pose)
    F, M = res0.base_wrench[:3], res0.base_wrench[3:]
    R, p = T[:3, :3], T[:3, 3]
    np.testing.assert_allclose(res1.base_wrench[:3], R.T @ F, atol=1e-13)  # [N]
    np.testing.assert_allclose(
        res1.base_wrench[3:], R.T @ (M - np.cross(p, F)), atol=1e-15
    )  # [N m]


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_beam_1_cut_loads_are_the_base_wrench_less_ring_0(preset, request):
    """Beam 1 carries everything the base carries except the loads applied to ring 0 (the
    channel nodes of C1, C3, C5, C7 there), moved to beam 1's tip, in its bending frame."""
    robot = request.getfixturevalue(preset)
    res, model, _ = loaded_case(robot)
    ring0 = [ld for ld in cable_node_loads(res, model) if ld[0] == 0]
    assert len(ring0) == 8  # two channel nodes of four cables
    W = res.base_wrench - wrench_about(ring0, np.zeros(3))
    tip = beam_tip_point(robot, res, 0)
    F, M = W[:3], W[3:] - np.cross(tip, W[:3])
    R_B = bending_frames(robot, res)[0]
    expected = [R_B[:, 0] @ F, R_B[:, 2] @ F, R_B[:, 1] @ M]
    scale = np.abs(res.beam_loads[0]).max()
    np.testing.assert_allclose(res.beam_loads[0], expected, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_every_cut_load_is_the_sum_of_the_loads_distal_of_it(preset, request):
    """For every beam: (F_r, F_z, M) equal the sum of all node forces and external loads
    on rings distal of its tip cut, moments about its tip point, in its bending frame."""
    robot = request.getfixturevalue(preset)
    res, model, ext = loaded_case(robot)
    loads = cable_node_loads(res, model) + ext
    frames = bending_frames(robot, res)
    for i in range(robot.n_beams):
        distal = [ld for ld in loads if ld[0] >= i + 1]
        W = wrench_about(distal, beam_tip_point(robot, res, i))
        R_B = frames[i]
        expected = [R_B[:, 0] @ W[:3], R_B[:, 2] @ W[:3], R_B[:, 1] @ W[3:]]
        scale = np.abs(W).max()
        np.testing.assert_allclose(res.beam_loads[i], expected, rtol=0, atol=1e-12 * scale)


# --------------------------------------------------------------------------------------
# 15. Superelastic vs linear material (same section)
# --------------------------------------------------------------------------------------


def test_superelastic_equals_linear_below_onset_and_bends_more_above(single):
    """``single`` against the same robot (same b = 0.225 mm) with a linear material: below
    the onset strain (1 %) every beam's secant stiffness is E I, so the shapes agree to
    round-off; above it the superelastic robot bends more."""
    mat = single.material
    linear = dataclasses.replace(single, material=Material(model="linear", E=mat.E, nu=mat.nu))
    low = tensions(C1=0.5, C2=0.3)
    se, li = ccrobot.solve(single, low), ccrobot.solve(linear, low)
    assert 1e-3 < se.peak_strain.max() < mat.eps_onset  # [-] measured 0.15 %
    np.testing.assert_allclose(se.state, li.state, rtol=1e-12, atol=1e-18)  # [m, rad]
    np.testing.assert_allclose(se.tip_pose, li.tip_pose, rtol=0, atol=1e-15)  # [m]
    high = tensions(C1=8.0)  # peak strain 3.7 % (the preset's 8 % is reached at 9.9 N)
    se, li = ccrobot.solve(single, high), ccrobot.solve(linear, high)
    assert se.converged and li.converged
    assert se.peak_strain.max() > mat.eps_onset
    assert tip_bending_angle(se) > 1.2 * tip_bending_angle(li)  # [rad]


def test_beam_thickness_factors(single_linear):
    """Unit factors change nothing (bitwise); a thinner beam in the bending plane bends more."""
    seg = single_linear.segments[0]
    unit = dataclasses.replace(single_linear, segments=(
        dataclasses.replace(seg, beam_thickness_factors=(1.0,) * seg.n_beams),))
    t = tensions(C1=3.0)
    a = ccrobot.solve(single_linear, t)
    b = ccrobot.solve(unit, t)
    np.testing.assert_array_equal(a.state, b.state)
    thin = dataclasses.replace(single_linear, segments=(
        dataclasses.replace(seg, beam_thickness_factors=(0.9,) + (1.0,) * (seg.n_beams - 1)),))
    c = ccrobot.solve(thin, t)
    # beam 1 (odd: C1's plane) is 0.9 thick: EI x 0.729, so it turns about 1/0.729 as much
    assert c.state[0, 2] / a.state[0, 2] == pytest.approx(1 / 0.729, rel=0.02)
    with pytest.raises(ValueError, match="beam_thickness_factors has 3 entries"):
        dataclasses.replace(seg, beam_thickness_factors=(1.0, 1.0, 1.0))
