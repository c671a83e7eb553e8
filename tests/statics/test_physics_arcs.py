"""Physics of the whole-robot static model, part 1: the capstan law along the solved cable
paths, the circular arc and every beam against its formula, the straight robot.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import (
    model_arrays,
)
from statics.cases import (
    CABLE_RADIUS,
    L_DUAL,
    L_SINGLE,
    deflection_sums,
    ring_frame,
    rot_z,
    tensions,
    with_mu,
)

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
    segment A; the four segment-B cables in segment B), dz = -sum T (h + 2 dL) / (E b w),
    h + 2 dL the modelled beam length (model.md 6)."""
    model = model_arrays(robot)
    dz = 0.0
    i = 0
    for seg in robot.segments:
        EA = robot.material.E * seg.beam_depth * seg.beam_thickness
        for _ in range(seg.n_beams):
            crossing = [a for a in range(8) if model.cross[a, i] >= 0]
            dz -= sum(t[a] for a in crossing) * (seg.beam_height + 2 * seg.root_length) / EA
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
    h = np.array([s.beam_height + 2 * s.root_length for s in robot.segments
                  for _ in range(s.n_beams)])  # the modelled beam length h + 2 dL [m]
    assert dz == pytest.approx(np.sum(res.beam_loads[:, 1] * h / EA), rel=1e-9)  # [m]
    # and the closed form from the tensions alone
    assert dz == pytest.approx(axial_shortening(robot, t), rel=1e-9)  # [m]
