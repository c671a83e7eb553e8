"""Evidence for the whole-robot static model (ccrobot.solve): identities and references.

Sections:

1. capstan law along the solved cable paths;
2. a pure cable moment: the uniform (circular-arc) fixed point, and every beam against the
   beam formulas of model.md section 3 for its own cut loads;
3. straight robot: zero and antagonistic tensions, axial compliance;
4. symmetries (single: mirrors; dual: rotation by 180 deg; C1 vs C3 is *not* a symmetry);
5. a cable bends the robot toward itself;
6. loading vs unloading friction;
7. global equilibrium and the F/T sensor frame; 8. cut-section consistency;
9. batch == single, parallel == serial; 10. fast path == per-beam loop reference;
11. warm start; 12. status codes; 13. contact loads; 14. bad inputs;
15. superelastic vs linear material; flat-buffer layout round trip.

Conventions: SI inside (m, rad, N, N m); a beam's index ``i`` below is 0-based (beam i + 1 of
model.md), its tip is ring i + 1. Ring k's frame is ``T_base_beam_tip[k - 1]`` (ring 0: the
base frame). Every preset has root length dL = 0, so the beam tip load point is the ring
origin.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ccrobot
from ccrobot.robot.description import Material
from ccrobot.statics import (
    CONVERGED,
    DIVERGED,
    MAX_ITERATIONS,
    NON_FINITE,
    STATUS_NAMES,
    model_arrays,
)
from ccrobot.statics import _entry as statics_entry
from ccrobot.statics import _layout as statics_layout

L_SINGLE = 20.1e-3  # undeformed length of the single-segment robot [m] (model.md section 1)
L_DUAL = 40.3e-3  # undeformed length of the dual-segment robot [m]
PITCH = 1.6e-3  # beam pitch: ring length + beam height [m]
CABLE_RADIUS = 1.3e-3  # cable pitch-circle radius [m]

# tensions index permutations of the symmetries (0-based cable index a -> image)
MIRROR_X = [4, 3, 2, 1, 0, 7, 6, 5]  # phi -> pi - phi: C1<->C5, C2<->C4, C6<->C8
MIRROR_Y = [0, 7, 6, 5, 4, 3, 2, 1]  # phi -> -phi: C2<->C8, C3<->C7, C4<->C6
ROTATE_180 = [4, 5, 6, 7, 0, 1, 2, 3]  # phi -> phi + pi


def with_mu(robot, mu):
    """``robot`` with cable friction coefficient ``mu``."""
    return dataclasses.replace(robot, cables=dataclasses.replace(robot.cables, mu=mu))


def tensions(**named):
    """(8,) tension vector from keyword names, e.g. tensions(C1=5.0) [N]."""
    t = np.zeros(8)
    for name, value in named.items():
        t[int(name[1:]) - 1] = value
    return t


def ring_frame(res, k):
    """4x4 pose of ring k in the base frame (single-case result)."""
    return np.eye(4) if k == 0 else res.T_base_beam_tip[k - 1]


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def bending_frames(robot, res):
    """(N, 3, 3) bending frames R_B = R_beam_base rz(alpha): alpha = 0 for the odd beams of a
    segment (1-based), pi/2 for the even ones (model.md section 1)."""
    alphas = [
        0.0 if j % 2 == 0 else math.pi / 2 for seg in robot.segments for j in range(seg.n_beams)
    ]
    return np.array([res.T_base_beam_base[i, :3, :3] @ rot_z(a) for i, a in enumerate(alphas)])


def tip_bending_angle(res):
    """Angle between the tip frame's z axis and the base z axis [rad]."""
    return np.arccos(np.clip(res.tip_pose[..., 2, 2], -1.0, 1.0))


def deflection_sums(points):
    """Capstan angle sums S_j (j = 0..n-2) of one cable polyline ``points`` (n, 3) [m]:
    deflection atan2(|u x v|, u . v) at every node proximal to span j, the base entry
    (incoming direction +z) included; and the unit span directions (n - 1, 3)."""
    d = np.diff(points, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    incoming = np.vstack([[0.0, 0.0, 1.0], u[:-1]])
    angle = np.arctan2(
        np.linalg.norm(np.cross(incoming, u), axis=1), np.einsum("ij,ij->i", incoming, u)
    )
    return np.cumsum(angle), u


def cable_node_loads(res, model):
    """Forces the cables exert on the structure, recomputed from ``cable_points`` and
    ``span_tensions``: list of (ring, point [m], force [N]) for every node except the base
    entries (those belong to the base).

    Span j (tension T_j, unit direction u_j from node j to j + 1) pulls node j toward node
    j + 1 (+T_j u_j) and node j + 1 toward node j (-T_j u_j); so an interior node carries
    T_j u_j - T_{j-1} u_{j-1} and the anchor -T_last u_last.
    """
    out = []
    for a in range(model.node_ring.shape[0]):
        n = model.n_nodes[a]
        P = res.cable_points[a, :n]
        T = res.span_tensions[a, : n - 1]
        d = np.diff(P, axis=0)
        pull = T[:, None] * d / np.linalg.norm(d, axis=1, keepdims=True)
        F = np.zeros((n, 3))
        F[:-1] += pull
        F[1:] -= pull
        for j in range(1, n):
            out.append((int(model.node_ring[a, j]), P[j], F[j]))
    return out


def wrench_about(loads, origin):
    """Sum of (ring, point, force) loads as [F, M about ``origin``] (6,)."""
    W = np.zeros(6)
    for _, point, force in loads:
        W[:3] += force
        W[3:] += np.cross(point - origin, force)
    return W


def contact_point(res, model, k, local):
    """Base-frame position of a point given in ring k's frame [m]."""
    return (ring_frame(res, k) @ np.r_[local, 1.0])[:3]


# --------------------------------------------------------------------------------------
# 1. Capstan law along the solved cable paths
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("unloading", [False, True], ids=["loading", "unloading"])
@pytest.mark.parametrize("preset", ["single", "dual"])
def test_span_tensions_follow_the_capstan_law_for_the_solved_routing(preset, unloading, request):
    """T_j = T0 exp(-/+ mu S_j) with S_j recomputed from the returned cable points: a 3D
    bend (both planes, both segments) so every deflection angle is nonzero."""
    robot = request.getfixturevalue(preset)
    model = model_arrays(robot)
    t0 = tensions(C1=4.0, C2=2.0, C3=1.0, C6=0.5, C8=0.7)
    res = ccrobot.solve(
        robot,
        t0,
        unloading=unloading,
        contact=ccrobot.Contact([0.05, -0.1, 0.0], s=0.6 * robot.length),
    )
    assert res.converged
    sign = 1.0 if unloading else -1.0
    for a in range(8):
        n = model.n_nodes[a]
        S, _ = deflection_sums(res.cable_points[a, :n])
        assert S[-1] > 1e-3  # [rad] the routing really deflects
        expected = t0[a] * np.exp(sign * robot.cables.mu * S)
        np.testing.assert_allclose(res.span_tensions[a, : n - 1], expected, rtol=1e-12)  # [-]
        assert np.all(np.isnan(res.span_tensions[a, n - 1 :]))  # past the last span
        assert np.all(np.isnan(res.cable_points[a, n:]))


def test_frictionless_cables_carry_uniform_tension(single):
    """mu = 0: every span of every cable carries its proximal tension, loading or not."""
    robot = with_mu(single, 0.0)
    model = model_arrays(robot)
    t0 = tensions(C1=5.0, C2=2.0, C4=1.0, C7=3.0)
    for unloading in (False, True):
        res = ccrobot.solve(robot, t0, unloading=unloading)
        assert res.converged
        for a in range(8):
            n = model.n_nodes[a]
            np.testing.assert_array_equal(res.span_tensions[a, : n - 1], t0[a])  # [N] exact


def test_cable_length_change_is_the_polyline_length_change(single):
    """cable_lengths = sum of span lengths of cable_points; the change is against the
    straight robot; pulling C1 shortens C1's path and lengthens its antagonist C5's."""
    model = model_arrays(single)
    straight = ccrobot.solve(single, np.zeros(8))
    res = ccrobot.solve(single, tensions(C1=5.0, C2=1.0))
    for a in range(8):
        n = model.n_nodes[a]
        length = np.linalg.norm(np.diff(res.cable_points[a, :n], axis=0), axis=1).sum()
        length0 = np.linalg.norm(np.diff(straight.cable_points[a, :n], axis=0), axis=1).sum()
        assert res.cable_lengths[a] == pytest.approx(length, abs=1e-15)  # [m]
        assert res.cable_length_change[a] == pytest.approx(length - length0, abs=1e-15)  # [m]
        assert straight.cable_length_change[a] == pytest.approx(0.0, abs=1e-15)  # [m]
    assert res.cable_length_change[0] < -1e-5 and res.cable_length_change[4] > 1e-5  # [m]


# --------------------------------------------------------------------------------------
# 2. A pure cable moment: circular arc; beams against the formulas of model.md section 3
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("beam", ["tbcm", "tbcm_e", "bcm", "eb"])
def test_frictionless_single_cable_gives_a_discrete_circular_arc(single_linear, beam):
    """mu = 0, tension on C1 only. Every odd beam sits between a span that starts in the
    channel top of the ring before it and ends at the channel bottom of the ring after the
    next (even) beam, with the same tension T: the loads of an odd beam in its own frame
    depend only on its own and its even neighbour's state. So the uniform state is an exact
    fixed point: all odd beams bend by the same angle, the even beams stay straight, every
    two-ring step is the same rigid motion (ring origins on a circle) and the tip is rotated
    by 6 theta about y. The converged states agree to the solver's tolerance."""
    robot = with_mu(single_linear, 0.0)
    T = 5.0
    res = ccrobot.solve(robot, tensions(C1=T), beam=beam, tol=1e-13)
    assert res.converged
    th = res.state[:, 2]
    odd, even = th[0::2], th[1::2]
    np.testing.assert_allclose(odd, odd[0], rtol=1e-12)  # [rad]
    np.testing.assert_allclose(
        res.state[0::2], np.broadcast_to(res.state[0], (6, 3)), rtol=1e-12, atol=1e-18
    )  # [m, m, rad]
    assert np.abs(even).max() < 1e-15  # [rad] (cos(pi/2) = 6e-17 couples the planes)
    assert np.abs(res.tip_position[1]) < 1e-15  # [m] planar in x-z
    # every two-ring step is the same rigid motion
    steps = [np.linalg.inv(ring_frame(res, k)) @ ring_frame(res, k + 2) for k in range(0, 11, 2)]
    for step in steps[1:]:
        np.testing.assert_allclose(step, steps[0], atol=1e-15)  # [m] and [-]
    # ring origins 0, 2, ..., 12 lie on one circle in the x-z plane
    pts = np.array([ring_frame(res, k)[[0, 2], 3] for k in range(0, 13, 2)])
    a, b, c = pts[0], pts[3], pts[6]
    A = 2 * np.array([b - a, c - a])
    centre = np.linalg.solve(A, [b @ b - a @ a, c @ c - a @ a])
    radii = np.linalg.norm(pts - centre, axis=1)
    np.testing.assert_allclose(radii, radii[0], rtol=1e-9)  # [-]
    # the tip is the arc's end: rotated by the sum of the odd beams' angles about +y
    total = 6 * odd[0]
    R_expected = np.array(
        [[math.cos(total), 0, math.sin(total)], [0, 1, 0], [-math.sin(total), 0, math.cos(total)]]
    )
    np.testing.assert_allclose(res.tip_pose[:3, :3], R_expected, atol=1e-14)  # [-]
    # magnitude: theta ~ m = T r_c h / EI (pure moment, small load). The moment arm shrinks
    # as the spans tilt, the span force adds f/2 and the compression p ~ 4e-3 stiffens:
    # each well below 1 %.
    seg = robot.segments[0]
    EI = robot.material.E * seg.beam_depth * seg.beam_thickness**3 / 12
    assert odd[0] == pytest.approx(T * CABLE_RADIUS * seg.beam_height / EI, rel=1e-2)


def test_friction_makes_the_arc_tighten_proximally(single_linear):
    """mu > 0: tension decays distally while loading (distal beams bend less) and grows
    while unloading (distal beams bend more): the odd-beam angles are strictly monotone."""
    load = ccrobot.solve(single_linear, tensions(C1=5.0))
    unload = ccrobot.solve(single_linear, tensions(C1=5.0), unloading=True)
    assert np.all(np.diff(load.state[0::2, 2]) < 0)
    assert np.all(np.diff(unload.state[0::2, 2]) > 0)


def model_md_coefficients(phi, beam):
    """G, P, Q, U, V of model.md section 3, written out independently of ccrobot.beams."""
    if beam in ("bcm", "eb"):
        phi = 0.0
    d = 1.0 + phi
    G = np.array([[12.0, -6.0], [-6.0, 4.0 + phi]]) / d
    if beam == "eb":
        Z = np.zeros((2, 2))
        return G, Z, Z, Z, Z
    P = (
        np.array(
            [
                [6 / 5 + 2 * phi, -1 / 10 + phi**2 / 2],
                [-1 / 10 + phi**2 / 2, 2 / 15 + phi / 6 - phi**2 / 6],
            ]
        )
        / d**2
    )
    q11 = -(1 / 700 + 3 * phi / 140 + phi**2 / 20 + phi**3 / 12) / d**3
    q22 = -(11 / 6300 + 83 * phi / 5040 + 3 * phi**2 / 80 + 31 * phi**3 / 720 + phi**4 / 144) / d**3
    Q = np.array([[q11, -q11 / 2], [-q11 / 2, q22]])
    if beam == "tbcm_e":
        vv = np.outer([1.0, -0.5], [1.0, -0.5])
        P = P + (phi / d) ** 2 * vv
        Q = Q + phi**2 * (2 + 5 * phi) / (60 * d**3) * vv
    return G, P, Q, P, Q


@pytest.mark.parametrize("beam", ["tbcm", "tbcm_e", "bcm", "eb"])
@pytest.mark.parametrize("preset", ["single_linear", "dual_linear"])
def test_every_beam_state_is_the_beam_formula_of_its_cut_loads(preset, beam, request):
    """At the converged state each beam's (r, z, theta) is the model.md section 3 response to
    its own reported cut loads: [f; m] = (G + p P + p^2 Q) xi, x = p e - xi'U xi/2 - p xi'V xi,
    with Phi = 12 k_s, k_s = k1 (1 + nu) w^2 / (6 h^2). Both bending planes and both segments
    (w = 0.6 and 0.4 mm) are loaded; linear material, so EI = E b w^3 / 12."""
    robot = request.getfixturevalue(preset)
    res = ccrobot.solve(
        robot,
        tensions(C1=5.0, C2=2.0, C3=1.5, C8=1.0),
        beam=beam,
        tol=1e-13,
        tip_force=[0.05, 0.02, -0.03],
    )
    assert res.converged
    nu, E = robot.material.nu, robot.material.E
    i = 0
    for seg in robot.segments:
        h, w, b = seg.beam_height, seg.beam_thickness, seg.beam_depth
        EI = E * b * w**3 / 12
        k1 = (12 + 11 * nu) / (10 + 10 * nu)
        phi = 12 * k1 * (1 + nu) * w**2 / (6 * h**2)
        G, P, Q, U, V = model_md_coefficients(phi, beam)
        e = w**2 / (12 * h**2)
        for _ in range(seg.n_beams):
            Fr, Fz, M = res.beam_loads[i]
            f, p, m = Fr * h**2 / EI, Fz * h**2 / EI, M * h / EI
            xi = np.linalg.solve(G + p * P + p * p * Q, [f, m])
            x = p * e - 0.5 * xi @ U @ xi - p * xi @ V @ xi
            r, z, th = res.state[i]
            assert th == pytest.approx(xi[1], abs=1e-12)  # [rad]
            assert r == pytest.approx(xi[0] * h, abs=1e-12 * h)  # [m]
            assert z == pytest.approx(h * (1 + x), abs=1e-12 * h)  # [m]
            i += 1
    assert np.abs(res.state[:, 2]).max() > 1e-3  # [rad] not a trivial state


# --------------------------------------------------------------------------------------
# 3. Straight robot
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("preset", "length"), [("single", L_SINGLE), ("dual", L_DUAL)])
def test_zero_tension_leaves_the_robot_straight(preset, length, request):
    robot = request.getfixturevalue(preset)
    res = ccrobot.solve(robot, np.zeros(8))
    assert res.converged
    np.testing.assert_allclose(res.tip_position, [0.0, 0.0, length], rtol=0, atol=1e-15)  # [m]
    twist = sum(seg.twist for seg in robot.segments)  # dual: segment B's -45 deg frame
    np.testing.assert_allclose(res.tip_pose[:3, :3], rot_z(twist), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(res.base_wrench, 0.0)  # [N, N m]
    np.testing.assert_array_equal(res.beam_loads, 0.0)


def axial_shortening(robot, t):
    """Straight robot, all deflection angles 0, so every span carries T0 (capstan with
    S = 0): each beam is compressed by the tensions of the cables crossing it (all eight in
    segment A; the four segment-B cables in segment B), dz = -sum T h / (E b w)."""
    model = model_arrays(robot)
    dz = 0.0
    i = 0
    for seg in robot.segments:
        EA = robot.material.E * seg.beam_depth * seg.beam_thickness
        for _ in range(seg.n_beams):
            crossing = [a for a in range(8) if model.cross[a, i] >= 0]
            dz -= sum(t[a] for a in crossing) * seg.beam_height / EA
            i += 1
    return dz


@pytest.mark.parametrize("case", ["C1=C5", "C3=C7", "all eight", "both pairs"])
@pytest.mark.parametrize(("preset", "length"), [("single", L_SINGLE), ("dual", L_DUAL)])
def test_antagonistic_tensions_keep_it_straight_and_only_shorten_it(preset, length, case, request):
    robot = request.getfixturevalue(preset)
    t = {
        "C1=C5": tensions(C1=3.0, C5=3.0),
        "C3=C7": tensions(C3=2.0, C7=2.0),
        "all eight": np.full(8, 1.5),
        "both pairs": tensions(C1=2.0, C5=2.0, C3=1.0, C7=1.0),
    }[case]
    res = ccrobot.solve(robot, t)
    assert res.converged
    assert np.hypot(*res.tip_position[:2]) < 1e-12  # [m]
    assert np.abs(res.state[:, 2]).max() < 1e-12  # [rad]
    dz = res.tip_position[2] - length
    assert dz < -1e-7  # [m] shorter
    # the solver's own cut loads give the same shortening, sum F_z h / (E A)
    model = model_arrays(robot)
    EA = robot.material.E * model.beam[:, 3] * model.beam[:, 2]
    h = np.array([s.beam_height for s in robot.segments for _ in range(s.n_beams)])
    assert dz == pytest.approx(np.sum(res.beam_loads[:, 1] * h / EA), rel=1e-9)  # [m]
    # and the closed form from the tensions alone
    assert dz == pytest.approx(axial_shortening(robot, t), rel=1e-9)  # [m]


# --------------------------------------------------------------------------------------
# 4. Symmetries
# --------------------------------------------------------------------------------------


GENERIC = np.array([2.0, 0.7, 1.1, 0.2, 0.4, 1.3, 0.3, 0.9])  # no symmetry of its own [N]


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
    tip = ring_frame(res, 1)[:3, 3]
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
        W = wrench_about(distal, ring_frame(res, i + 1)[:3, 3])
        R_B = frames[i]
        expected = [R_B[:, 0] @ W[:3], R_B[:, 2] @ W[:3], R_B[:, 1] @ W[3:]]
        scale = np.abs(W).max()
        np.testing.assert_allclose(res.beam_loads[i], expected, rtol=0, atol=1e-12 * scale)


# --------------------------------------------------------------------------------------
# 9. Batch == single; parallel == serial
# --------------------------------------------------------------------------------------

RESULT_ARRAYS = (
    "state",
    "T_base_beam_base",
    "T_base_beam_tip",
    "tip_pose",
    "cable_points",
    "span_tensions",
    "cable_lengths",
    "cable_length_change",
    "base_wrench",
    "peak_strain",
    "beam_loads",
    "status",
    "iterations",
    "residual",
)


def assert_results_equal(a, b):
    for name in RESULT_ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("shape", [(), (7,), (3, 4)])
def test_batch_equals_single_solves(dual, shape):
    """Each element of a batch (tensions, per-element contact forces, unloading flags)
    equals its own single solve bit for bit (one compiled element solver; batches of more
    than 8 go parallel by default)."""
    rng = np.random.default_rng(7)
    t = rng.uniform(0.0, 2.5, (*shape, 8))
    unloading = rng.random(shape) < 0.5
    force = rng.normal(0.0, 0.1, (*shape, 3))
    s, theta = 0.7 * dual.length, 0.4
    batch = ccrobot.solve(
        dual, t, unloading=unloading, contact=ccrobot.Contact(force, s=s, theta=theta)
    )
    assert batch.status.shape == shape and batch.state.shape == (*shape, 24, 3)
    assert batch.cable_points.shape[:-3] == shape
    assert np.all(batch.converged)
    for idx in np.ndindex(*shape):
        one = ccrobot.solve(
            dual,
            t[idx],
            unloading=bool(unloading[idx]),
            contact=ccrobot.Contact(force[idx], s=s, theta=theta),
        )
        for name in RESULT_ARRAYS:
            np.testing.assert_array_equal(
                getattr(batch, name)[idx], getattr(one, name), err_msg=f"{name}{idx}"
            )


def test_contact_force_broadcasts_over_the_batch(single):
    """A (3,) contact force and a (3,) tip force apply to every element."""
    t = np.linspace(0.5, 4.0, 6)[:, None] * tensions(C1=1.0, C2=0.5)
    contact = ccrobot.Contact([0.05, 0.0, 0.0], s=0.01)
    batch = ccrobot.solve(single, t, contact=contact, tip_force=[0.0, 0.02, 0.0])
    for k in range(6):
        one = ccrobot.solve(single, t[k], contact=contact, tip_force=[0.0, 0.02, 0.0])
        np.testing.assert_array_equal(batch.state[k], one.state)
        np.testing.assert_array_equal(batch.base_wrench[k], one.base_wrench)


def test_parallel_equals_serial(dual):
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 3.0, (20, 8))
    unloading = rng.random(20) < 0.5
    par = ccrobot.solve(dual, t, unloading=unloading, parallel=True)
    ser = ccrobot.solve(dual, t, unloading=unloading, parallel=False)
    assert_results_equal(par, ser)


# --------------------------------------------------------------------------------------
# 10. Fast path == per-beam loop reference
# --------------------------------------------------------------------------------------

LOOP_CASES = {
    "single-linear tbcm": ("single_linear", dict(tensions=tensions(C1=5.0, C2=1.0))),
    "single tbcm_e unloading": (
        "single",
        dict(tensions=tensions(C1=6.0, C4=2.0), unloading=True, beam="tbcm_e"),
    ),
    "dual bcm contact": (
        "dual",
        dict(
            tensions=tensions(C1=2.0, C2=3.0),
            beam="bcm",
            contact=ccrobot.Contact([0.1, 0.2, 0.0], s=0.03),
        ),
    ),
    "dual-linear eb tip force": (
        "dual_linear",
        dict(tensions=tensions(C3=4.0, C6=3.0), beam="eb", tip_force=[0.0, 0.1, -0.05]),
    ),
}


@pytest.mark.parametrize("case", list(LOOP_CASES))
def test_fast_path_equals_the_loop_reference(case, request):
    preset, kw = LOOP_CASES[case]
    robot = request.getfixturevalue(preset)
    fast = ccrobot.solve(robot, tol=1e-12, **kw)
    loop = ccrobot.solve(robot, tol=1e-12, method="loop", **kw)
    assert fast.converged and loop.converged
    assert loop.info["method"] == "loop"
    np.testing.assert_allclose(fast.state[:, [0, 1]], loop.state[:, [0, 1]], atol=1e-9)  # [m]
    np.testing.assert_allclose(fast.state[:, 2], loop.state[:, 2], atol=1e-9)  # [rad]
    np.testing.assert_allclose(fast.tip_pose[:3, 3], loop.tip_pose[:3, 3], atol=1e-9)  # [m]
    np.testing.assert_allclose(fast.tip_pose[:3, :3], loop.tip_pose[:3, :3], atol=1e-9)
    assert np.abs(fast.state[:, 2]).max() > 5e-3  # [rad] a real deflection


# --------------------------------------------------------------------------------------
# 11. Warm start
# --------------------------------------------------------------------------------------


def test_warm_start_from_the_solution_converges_in_one_iteration(dual):
    t = tensions(C1=4.0, C2=2.0)
    cold = ccrobot.solve(dual, t)
    for x0 in (cold, cold.state):
        warm = ccrobot.solve(dual, t, x0=x0)
        assert warm.converged and warm.iterations == 1
        np.testing.assert_array_equal(warm.state, cold.state)


def test_warm_start_from_a_neighbouring_load_saves_iterations(dual):
    """A load 0.1 % away (a control loop's next sample): 6 iterations instead of 8. (The
    iteration converges linearly, so the saving shrinks with the distance: measured, a
    2.5 % step saves nothing on ``dual``.)"""
    near = tensions(C1=4.0, C2=2.0)
    cold_near = ccrobot.solve(dual, near)
    cold = ccrobot.solve(dual, near * 1.001)
    warm = ccrobot.solve(dual, near * 1.001, x0=cold_near)
    assert warm.converged and cold.converged
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.state, cold.state, atol=1e-9)  # [m, rad]


# --------------------------------------------------------------------------------------
# 12. Status codes
# --------------------------------------------------------------------------------------

STATUS_OPTS = dict(max_iter=5, continuation=False, max_beam_angle=0.5)


def test_converged_max_iterations_and_diverged_in_one_batch(single):
    """One batch, shared options (5 iterations, no continuation, 0.5 rad beam limit):
    0.5 N converges in 4 iterations; 9 N needs 11 (its solution has beams below 0.5 rad);
    20 N has an equilibrium with beams at 0.82 rad, beyond the limit. Every non-converged
    element reports a residual >= tol, and raise_for_status raises."""
    t = np.array([tensions(C1=0.5), tensions(C1=9.0), tensions(C1=20.0)])
    res = ccrobot.solve(single, t, **STATUS_OPTS)
    np.testing.assert_array_equal(res.status, [CONVERGED, MAX_ITERATIONS, DIVERGED])
    assert list(res.status_names) == ["converged", "max_iterations", "diverged"]
    assert STATUS_NAMES == {0: "converged", 1: "max_iterations", 2: "non_finite", 3: "diverged"}
    assert res.residual[0] < 1e-10
    assert np.all(res.residual[1:] >= 1e-10)
    assert res.iterations[1] == 5
    with pytest.raises(RuntimeError, match="2 of 3"):
        res.raise_for_status()
    # the codes are honest: with the defaults both hard cases have a solution, the 9 N one
    # inside the beam limit, the 20 N one beyond it
    full = ccrobot.solve(single, t[1:])
    assert np.all(full.converged)
    assert np.abs(full.state[0, :, 2]).max() < 0.5 < np.abs(full.state[1, :, 2]).max()
    assert ccrobot.solve(single, t[:1], **STATUS_OPTS).raise_for_status().converged.all()


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_every_status_code_in_one_batch(single):
    t = np.array([tensions(C1=0.5), tensions(C1=9.0), np.zeros(8), tensions(C1=20.0)])
    tip_force = np.zeros((4, 3))
    tip_force[2, 0] = 1e300  # [N] overflows the beam's axial response
    res = ccrobot.solve(single, t, tip_force=tip_force, **STATUS_OPTS)
    loop = ccrobot.solve(single, t[2], tip_force=tip_force[2], method="loop", **STATUS_OPTS)
    assert loop.status == NON_FINITE
    np.testing.assert_array_equal(res.status, [CONVERGED, MAX_ITERATIONS, NON_FINITE, DIVERGED])


def test_a_buckled_element_never_reports_a_converged_residual(single):
    res = ccrobot.solve(single, tensions(C1=1e300), continuation=False)
    assert res.status == DIVERGED
    assert res.residual >= 1e-10


def test_one_absurd_load_does_not_raise_for_the_batch(single):
    tip_force = np.zeros((2, 3))
    tip_force[1, 0] = 2.4e8  # [N]
    res = ccrobot.solve(single, np.zeros((2, 8)), tip_force=tip_force)
    assert res.status[0] == CONVERGED and res.status[1] != CONVERGED


def test_raise_for_status_passes_for_an_all_converged_batch(single):
    res = ccrobot.solve(single, np.linspace(0, 3, 4)[:, None] * np.eye(8)[0])
    assert res.raise_for_status() is res


# --------------------------------------------------------------------------------------
# 13. Contact
# --------------------------------------------------------------------------------------


def evaluate_at(robot, state, t, **kw):
    """Outputs at a given state: one map evaluation, no update (max_iter = 1 returns the
    starting iterate with every output evaluated there)."""
    return ccrobot.solve(robot, t, x0=state, max_iter=1, continuation=False, **kw)


def test_contact_loads_exactly_the_beams_proximal_of_its_ring(single):
    """At one and the same state, adding a contact on ring 6 changes the cut loads of
    beams 1..6 by exactly (F_c, (q - P_tip) x F_c) in their bending frames and leaves beams
    7..12 unchanged bit for bit; the base wrench gains (F_c, q x F_c)."""
    model = model_arrays(single)
    t = GENERIC
    state = ccrobot.solve(single, t).state
    s = model.ring_start[6] + 0.45e-3  # [m] middle of ring 6
    force = np.array([0.1, -0.2, 0.05])  # [N]
    contact = ccrobot.Contact(force, s=s, theta=1.0)
    free = evaluate_at(single, state, t)
    touched = evaluate_at(single, state, t, contact=contact)
    np.testing.assert_array_equal(touched.state, free.state)
    r_c = single.outer_diameter / 2
    q = contact_point(free, model, 6, [r_c * math.cos(1.0), r_c * math.sin(1.0), 0.45e-3])
    np.testing.assert_array_equal(touched.beam_loads[6:], free.beam_loads[6:])
    frames = bending_frames(single, free)
    for i in range(6):
        M = np.cross(q - ring_frame(free, i + 1)[:3, 3], force)
        R_B = frames[i]
        delta = [R_B[:, 0] @ force, R_B[:, 2] @ force, R_B[:, 1] @ M]
        np.testing.assert_allclose(
            touched.beam_loads[i] - free.beam_loads[i], delta, rtol=0, atol=1e-14
        )  # [N, N m]
    np.testing.assert_allclose(
        touched.base_wrench - free.base_wrench, np.r_[force, np.cross(q, force)], rtol=0, atol=1e-14
    )


def test_frictionless_contact_leaves_the_distal_beams_alone(single):
    """mu = 0, C1 only, contact on ring 6 (where C1's spans start and end): the beams
    distal of ring 6 form a closed subsystem, so their states and cut loads at equilibrium
    do not change, while the proximal ones do. With friction the contact changes the
    proximal deflections, hence the distal tensions (capstan), and so the distal beams."""
    model = model_arrays(single)
    s = model.ring_start[6] + 0.45e-3
    contact = ccrobot.Contact([-0.3, 0.1, 0.0], s=s)
    robot = with_mu(single, 0.0)
    free = ccrobot.solve(robot, tensions(C1=4.0), tol=1e-13)
    touched = ccrobot.solve(robot, tensions(C1=4.0), contact=contact, tol=1e-13)
    np.testing.assert_allclose(touched.state[6:], free.state[6:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(touched.beam_loads[6:], free.beam_loads[6:], rtol=1e-10, atol=1e-16)
    assert np.abs(touched.state[:6, 2] - free.state[:6, 2]).max() > 1e-3  # [rad]
    free_mu = ccrobot.solve(single, tensions(C1=4.0), tol=1e-13)
    touched_mu = ccrobot.solve(single, tensions(C1=4.0), contact=contact, tol=1e-13)
    assert np.abs(touched_mu.state[6:, 2] - free_mu.state[6:, 2]).max() > 1e-6  # [rad]


def test_contact_at_the_tip_on_the_backbone_equals_tip_force(dual):
    force = [0.05, -0.1, 0.02]
    a = ccrobot.solve(
        dual, tensions(C1=3.0, C2=1.0), contact=ccrobot.Contact(force, s=dual.length, radius=0.0)
    )
    b = ccrobot.solve(dual, tensions(C1=3.0, C2=1.0), tip_force=force)
    assert_results_equal(a, b)


def test_a_point_on_a_beam_attaches_to_the_nearer_ring(single):
    """Beam 1 spans s in (0.9, 1.6) mm: 1.0 mm goes to ring 0's distal face, 1.5 mm to ring
    1's proximal face; the same holds on a later beam."""
    model = model_arrays(single)
    t = tensions(C1=2.0)
    force = [0.2, 0.0, 0.1]  # [N] in the odd beams' bending plane (ring 1 bends beam 1)

    def tip_with_contact_at(s):
        return ccrobot.solve(single, t, contact=ccrobot.Contact(force, s=s, theta=0.5)).tip_pose

    for k in (0, 7):
        end = model.ring_start[k] + model.ring_length[k]  # proximal end of beam k + 1
        start = model.ring_start[k + 1]  # its distal end
        np.testing.assert_array_equal(tip_with_contact_at(end + 0.1e-3), tip_with_contact_at(end))
        np.testing.assert_array_equal(
            tip_with_contact_at(start - 0.1e-3), tip_with_contact_at(start)
        )
        assert not np.array_equal(tip_with_contact_at(end), tip_with_contact_at(start))


# --------------------------------------------------------------------------------------
# 14. Bad inputs
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(tensions=[math.nan] + [0.0] * 7), r"tensions\[.*0.*\] = nan.*finite"),
        (dict(tensions=[0.0, -1.0] + [0.0] * 6), r"tensions\[.*1.*\] = -1.0 N.*>= 0.*C2"),
        (dict(tensions=[0.0] * 7), r"tensions have shape \(7,\).*8 cables"),
        (dict(tensions={"C9": 1.0}), r"unknown cable name 'C9'"),
        (dict(tensions={"C1": 1.0}, contact=ccrobot.Contact([0.1, 0, 0], s=-1e-3)), r"contact\.s"),
        (
            dict(tensions={"C1": 1.0}, contact=ccrobot.Contact([0.1, 0, 0], s=0.0202)),
            r"contact\.s = 20\.2 mm.*outside",
        ),
        (dict(tensions={"C1": 1.0}, tip_force=[0.0, math.nan, 0.0]), r"tip_force"),
        (dict(tensions={"C1": 1.0}, tip_force=[0.0, 1.0]), r"tip_force has shape"),
        (dict(tensions={"C1": 1.0}, beam="timoshenko"), r"beam = 'timoshenko'"),
        (dict(tensions={"C1": 1.0}, method="newton"), r"method = 'newton'"),
        (dict(tensions={"C1": 1.0}, tol=0.0), r"tol = 0\.0"),
        (dict(tensions={"C1": 1.0}, max_iter=0), r"max_iter = 0"),
        (dict(tensions={"C1": 1.0}, anderson=-1), r"anderson = -1"),
        (dict(tensions={"C1": 1.0}, x0=np.zeros((5, 3))), r"x0 has shape"),
        (dict(tensions=np.ones((2, 8)), unloading=[True, False, True]), r"unloading has shape"),
    ],
)
def test_bad_solve_inputs_raise_value_error_naming_the_field(single, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.solve(single, **kwargs)


def test_bad_tension_message_shows_a_plain_index(single):
    t = np.zeros((3, 8))
    t[2, 0] = math.nan
    with pytest.raises(ValueError, match=r"tensions\[2, 0\] = nan"):
        ccrobot.solve(single, t)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(force=[0.0, math.nan, 0.0], s=0.01), r"contact\.force .*finite"),
        (dict(force=[0.0, 1.0], s=0.01), r"contact\.force has shape"),
        (dict(force=[0.0, 0.0, 1.0], s=math.nan), r"contact\.s"),
        (dict(force=[0.0, 0.0, 1.0], s=0.01, radius=-1e-3), r"contact\.radius"),
    ],
)
def test_bad_contact_raises_value_error_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.Contact(**kwargs)


# --------------------------------------------------------------------------------------
# 15. Superelastic vs linear material (same section)
# --------------------------------------------------------------------------------------


def test_superelastic_equals_linear_below_onset_and_bends_more_above(single):
    """``single`` against the same robot (same b = 0.155 mm) with a linear material: below
    the onset strain (1 %) every beam's secant stiffness is E I, so the shapes agree to
    round-off; above it the superelastic robot bends more."""
    mat = single.material
    linear = dataclasses.replace(single, material=Material(model="linear", E=mat.E, nu=mat.nu))
    low = tensions(C1=0.5, C2=0.3)
    se, li = ccrobot.solve(single, low), ccrobot.solve(linear, low)
    assert 1e-3 < se.peak_strain.max() < mat.eps_onset  # [-] measured 0.21 %
    np.testing.assert_allclose(se.state, li.state, rtol=1e-12, atol=1e-18)  # [m, rad]
    np.testing.assert_allclose(se.tip_pose, li.tip_pose, rtol=0, atol=1e-15)  # [m]
    high = tensions(C1=6.0)
    se, li = ccrobot.solve(single, high), ccrobot.solve(linear, high)
    assert se.converged and li.converged
    assert se.peak_strain.max() > mat.eps_onset
    assert tip_bending_angle(se) > 1.2 * tip_bending_angle(li)  # [rad]


# --------------------------------------------------------------------------------------
# Flat-buffer layout (ccrobot.statics.layout) round trip
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_packed_model_buffers_round_trip_to_the_named_arrays(preset, request):
    model = model_arrays(request.getfixturevalue(preset))
    fmodel, imodel = statics_layout.pack_model(model)
    (
        beam,
        ring_pre,
        node_ring,
        node_local,
        n_nodes,
        cross,
        material,
        mu,
        T_base_sensor,
        straight_lengths,
    ) = statics_entry.model_views(fmodel, imodel)
    np.testing.assert_array_equal(beam, model.beam)
    np.testing.assert_array_equal(ring_pre, model.ring_pre)
    np.testing.assert_array_equal(node_ring, model.node_ring)
    np.testing.assert_array_equal(node_local, model.node_local)
    np.testing.assert_array_equal(n_nodes, model.n_nodes)
    np.testing.assert_array_equal(cross, model.cross)
    np.testing.assert_array_equal(material, model.material)
    np.testing.assert_array_equal(T_base_sensor, model.T_base_sensor)
    np.testing.assert_array_equal(straight_lengths, model.straight_lengths)
    assert mu == model.mu


def test_output_buffer_unpacks_into_the_documented_shapes(dual):
    model = model_arrays(dual)
    n, (nc, J) = model.n_beams, model.node_ring.shape
    fout = statics_layout.output_buffer(5, n, J, nc)
    out = statics_layout.unpack_outputs(fout, (5,), n, J, nc)
    assert out["state"].shape == (5, n, 3) and out["tip_pose"].shape == (5, 4, 4)
    assert out["cable_points"].shape == (5, nc, J, 3)
    assert out["span_tensions"].shape == (5, nc, J - 1)
    assert sum(v.size for v in out.values()) == fout.size
    assert all(np.shares_memory(v, fout) for v in out.values())  # views, no copies


def test_light_output_equals_full_output_where_present(dual):
    """full_output=False drops only the memory-heavy arrays; the rest is bitwise the same."""
    t = np.array([tensions(C1=4.0, C2=1.0), tensions(C3=2.0, C4=0.5), tensions(C5=1.0)])
    full = ccrobot.solve(dual, t, tip_force=[0.0, 0.05, 0.0], parallel=True)
    light = ccrobot.solve(dual, t, tip_force=[0.0, 0.05, 0.0], parallel=True, full_output=False)
    for name in ("state", "tip_pose", "cable_lengths", "cable_length_change", "base_wrench",
                 "peak_strain", "beam_loads", "status", "iterations", "residual"):
        np.testing.assert_array_equal(getattr(light, name), getattr(full, name), err_msg=name)
    for name in ("T_base_beam_base", "T_base_beam_tip", "cable_points", "span_tensions"):
        assert getattr(light, name) is None


def test_several_contacts(single):
    """A list of one contact equals the contact; two contacts load the base with both forces;
    more than MAX_CONTACTS is refused."""
    c1 = ccrobot.Contact(force=[0.0, 0.1, 0.0], s=0.010, theta=math.pi / 2)
    c2 = ccrobot.Contact(force=[-0.05, 0.0, 0.02], s=0.018, theta=0.0)
    t = tensions(C1=2.0)
    one = ccrobot.solve(single, t, contact=c1)
    listed = ccrobot.solve(single, t, contact=[c1])
    np.testing.assert_array_equal(one.state, listed.state)
    both = ccrobot.solve(single, t, contact=[c1, c2], tip_force=[0.0, 0.0, -0.1])
    assert both.converged
    # base force = span 0 of every cable pulling back along itself + all three external forces
    u0 = both.cable_points[:, 1] - both.cable_points[:, 0]
    u0 /= np.linalg.norm(u0, axis=1, keepdims=True)
    cables = -(both.span_tensions[:, :1] * u0).sum(axis=0)
    external = np.array(c1.force) + c2.force + [0.0, 0.0, -0.1]
    np.testing.assert_allclose(both.base_wrench[:3], cables + external, atol=1e-12)  # [N]
    with pytest.raises(ValueError, match="at most 4"):
        ccrobot.solve(single, t, contact=[c1] * 5)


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
