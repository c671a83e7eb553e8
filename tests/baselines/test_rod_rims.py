"""The rims of the Cosserat rod (a unilateral contact between neighbouring rings): unchanged
where every notch stays open, gap >= 0 / force >= 0 / complementarity where one closes, the
same closures as the core model, an internal force (the base wrench's equilibrium), and the
gap's definition against the core's formula on the rod's own in-plane state."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import rod_model, solve_rod
from ccrobot.statics import model_arrays
from ccrobot.statics.model import B_DL, B_GAP, B_H, B_RIM

DUAL_CLOSING = {"C1": 9.5, "C2": 4.3}  # segment A's top tension plus segment B's
# solver tolerance of the rims' gap [m]: the 1-D rim-force solve stops at |g| < 1e-12 h (h
# ~1.1 mm) or at a round-off-narrow bracket; 1e-12 m = 1e-6 um leaves room for both
GAP_TOL = 1e-12


@pytest.fixture(scope="module")
def dual_closing():
    robot = ccrobot.load_robot("dual")
    return robot, solve_rod(robot, DUAL_CLOSING), ccrobot.solve(robot, DUAL_CLOSING)


def _rims_out_of_reach(robot):
    """The same robot with rims of radius 1 um: the notch gap stays ~h_gap, nothing closes."""
    segs = tuple(dataclasses.replace(s, rim_radius=1e-6) for s in robot.segments)
    return dataclasses.replace(robot, segments=segs)


def test_open_notches_unchanged(single):
    # every notch open: the solve is the rod's without rims, bit for bit, and the tip is the
    # one the rod gave before it had rims (the values of that rod, same inputs) [m]
    res = solve_rod(single, {"C1": 5.0})
    far = solve_rod(_rims_out_of_reach(single), {"C1": 5.0})
    assert res.converged and np.all(res.rim_force == 0.0) and res.min_ring_gap > 6e-4
    for name in ("tip_pose", "state", "base_wrench", "span_tensions", "peak_strain", "beam_loads"):
        assert np.array_equal(getattr(res, name), getattr(far, name)), name
    assert int(res.iterations) == int(far.iterations)
    # the rod before it had rims gave this tip on the preset as it was then (web depth
    # 0.225 mm, every other number as now) [m]
    b225 = tuple(dataclasses.replace(s, beam_depth=0.225e-3) for s in single.segments)
    old = solve_rod(dataclasses.replace(single, segments=b225), {"C1": 5.0})
    before = [2.4628276115620682e-03, 1.2619818260619162e-19, 1.9890413720757862e-02]
    assert np.allclose(old.tip_position, before, rtol=0, atol=1e-15)


def test_closing_case_gap_force_complementarity(dual_closing):
    robot, res, _ = dual_closing
    assert res.converged, res.status_names
    assert res.ring_gap.shape == res.rim_force.shape == (robot.n_beams,)
    closed = res.closed_notches
    assert closed[0]  # before the rims: 27.5 deg, 126 um through its neighbour
    assert res.min_ring_gap >= -GAP_TOL  # [m]
    assert np.all(res.rim_force >= 0.0)  # [N]
    assert np.all(np.abs(res.ring_gap[closed]) <= GAP_TOL)  # closed: at zero gap [m]
    assert np.all(res.rim_force[~closed] == 0.0) and np.all(res.ring_gap[~closed] > 1e-6)
    assert np.max(np.abs(res.ring_gap * res.rim_force)) <= GAP_TOL * 1.0  # [m N], N < 1 N
    # the closed notch stops at the closure angle (about h_gap / r_rim), where the core's
    # closed notch stops too [deg]
    th = np.degrees(res.state[0, 2])
    assert th == pytest.approx(23.1, abs=0.1)
    assert np.degrees(dual_closing[2].state[0, 2]) == pytest.approx(th, abs=0.1)


def test_closing_case_agrees_with_the_core_on_closures(dual_closing):
    # both models close notch 0 and only it, with rim forces within 10 % (0.80 / 0.76 N);
    # the nearest open notch (2) stays open in both, by 1-6 um [m]
    _, rod, core = dual_closing
    assert np.array_equal(rod.closed_notches, core.closed_notches)
    assert list(np.nonzero(rod.closed_notches)[0]) == [0]
    assert rod.rim_force[0] == pytest.approx(core.rim_force[0], rel=0.1)
    assert rod.ring_gap[2] > 0.5e-6 and core.ring_gap[2] > 0.5e-6
    # with the rims in both, the tips are within 0.3 mm (5.7 mm when the rod had none) [m]
    assert np.linalg.norm(rod.tip_position - core.tip_position) < 0.3e-3


def test_rim_force_is_internal(dual_closing):
    # the rims push the two rings of a notch apart, an internal pair: the sensed wrench is
    # still the drive tensions along their entries (F_s - sum T_a d_a = F_c = 0) and their
    # moments about the sensor, to the solver's tolerance (tip wrench < tol EI/h^2) [N, N m]
    from ccrobot.baselines._rod_result import entry_directions

    robot, res, _ = dual_closing
    assert res.rim_force[0] > 0.5
    atol = 1e-9 * rod_model(robot).scale[0]  # ~1e-7 N
    d = entry_directions(robot)
    T = np.zeros(8)
    T[0], T[1] = DUAL_CLOSING["C1"], DUAL_CLOSING["C2"]
    R = np.asarray(robot.T_base_sensor)[:3, :3]
    o = np.asarray(robot.T_base_sensor)[:3, 3]
    F_s = R @ res.sensed_wrench[:3]
    M_s = R @ res.sensed_wrench[3:]  # about the sensor origin, in the base frame
    assert np.allclose(F_s, T @ d, rtol=0, atol=atol)
    entries = res.cable_points[:, 0]
    M = np.cross(entries - o, T[:, None] * d).sum(axis=0)
    assert np.allclose(M_s, M, rtol=0, atol=atol * robot.length)


def test_gap_is_the_cores_formula_on_the_rods_state():
    # single, C1: the even beams bend in their plane only, where the rod's gap (from the ring
    # poses) must equal the core's g = z - r sin(theta) - dL cos(theta) - dL - h + h_gap on
    # the rod's own in-plane tip state [m]
    robot = ccrobot.load_robot("single")
    res = solve_rod(robot, {"C1": 9.5})
    beam = model_arrays(robot).beam
    z, th = res.state[:, 1], res.state[:, 2]
    dL, r = beam[:, B_DL], beam[:, B_RIM]
    h = beam[:, B_H] - 2 * dL
    g = z - r * np.abs(np.sin(th)) - dL * np.cos(th) - dL - h + beam[:, B_GAP]
    assert np.allclose(res.ring_gap[::2], g[::2], rtol=0, atol=1e-12)
    assert res.min_ring_gap < 3e-4  # a bent case, not the straight gap


def test_batch_equals_single_with_rims(dual, dual_closing):
    T = np.zeros((2, 8))
    T[0, 0], T[0, 1] = DUAL_CLOSING["C1"], DUAL_CLOSING["C2"]
    T[1, 0], T[1, 2], T[1, 1] = 4.0, 4.0, 2.0
    batch = solve_rod(dual, T)
    for k in range(2):
        # case 0 on its own is the module's closing case (the same tensions)
        one = dual_closing[1] if k == 0 else solve_rod(dual, T[k])
        for name in ("ring_gap", "rim_force", "tip_pose"):
            assert np.array_equal(getattr(batch, name)[k], getattr(one, name)), (k, name)
    assert batch.closed_notches[0].any() and not batch.closed_notches[1].any()


def test_closure_angle_is_the_rim_geometry():
    # the notch closes where the rim gap reaches 0: about h_gap / r_rim rad of rotation
    # (model.md); a notch half as tall closes at about half the angle [rad]
    robot = ccrobot.load_robot("single")
    short = dataclasses.replace(
        robot, segments=tuple(dataclasses.replace(s, notch_gap=0.35e-3) for s in robot.segments)
    )
    res = solve_rod(short, {"C1": 9.5})
    assert res.converged and res.closed_notches[0]
    th = res.state[0, 2]
    assert th == pytest.approx(math.asin(0.35e-3 / 1.75e-3), rel=0.1)
    assert res.min_ring_gap >= -GAP_TOL
