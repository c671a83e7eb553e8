"""The drive's tuning (docs/twin.md 1): the tops of the Table 2 strokes stay inside the presets'
operating range (pulled cables at or below 9.5 N on segment A, 4.3 N on segment B; the core
model under the strain limit at the truth's top tensions) and still cover most of it."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.twin.actuation import Drive
from ccrobot.twin.protocols import Protocol, get_protocol, solve_truth_trajectory
from ccrobot.twin.truth import make_truth


def _top(name: str):
    """Truth at the top of the stroke (2 knots per stroke: the top's tensions agree with the
    16-knot run to 0.01 N), and the core model at those tensions (no tip load)."""
    p0 = get_protocol(name)
    p = Protocol(p0.name, p0.plane, p0.load_g, p0.travel_max, p0.speed, 1, p0.rest, 2)
    truth = make_truth(p.robot, seed=0, gravity=p.gravity)
    traj = solve_truth_trajectory(p, truth, Drive())
    i = int(np.flatnonzero((traj.travel == p.travel_max) & ~traj.unloading)[0])
    top = traj.results[i]
    assert top.converged
    core = ccrobot.solve(ccrobot.load_robot(p.robot), top.tensions)
    return top, core


def _bend_deg(pose) -> float:
    return float(np.degrees(np.arccos(np.clip(np.asarray(pose)[2, 2], -1.0, 1.0))))


def test_drive_default_compliance():
    assert Drive().compliance == pytest.approx(0.41e-3)  # m/N


# docs/twin.md section 1, "At 0.41 mm/N": the pulled cables' tensions [N], truth tip angle,
# core tip angle [deg], core peak strain [%] (no tip load) and, for the 25 g cases, the core
# with the weight at the tip [deg, %]. Stated to 0.01 N, 0.1 deg, 0.1 %; the 2-knot stroke
# here reaches the 16-knot run's top tensions to 0.01 N, so tensions are pinned to 0.015 N.
DOCUMENTED_TOPS = [
    ("A-0g", {0: 4.48, 1: 3.23, 7: 3.23}, 54.0, 52.7, 5.6, None),
    ("A-25g", {0: 4.96, 1: 3.57, 7: 3.57}, 44.1, 68.9, 7.5, (41.7, 4.4)),
    ("B-0g", {2: 4.48, 1: 3.23, 3: 3.23}, 54.1, 52.7, 5.8, None),
    ("B-25g", {2: 4.90, 1: 3.53, 3: 3.53}, 45.4, 66.8, 7.5, (43.5, 4.4)),
    ("C-0g", {1: 3.27, 0: 2.11, 2: 2.11}, 43.2, 43.2, 1.9, None),
    ("C-25g", {1: 4.04, 0: 2.50, 2: 2.48}, 27.0, 67.1, 4.3, (28.4, 3.4)),
]


@pytest.mark.parametrize(("name", "tensions", "truth_deg", "core_deg", "core_pct", "loaded"),
                         DOCUMENTED_TOPS, ids=[c[0] for c in DOCUMENTED_TOPS])
def test_top_of_each_stroke_is_the_documented_one(name, tensions, truth_deg, core_deg,
                                                  core_pct, loaded):
    top, core = _top(name)
    for cable, T in tensions.items():
        assert top.tensions[cable] == pytest.approx(T, abs=0.015)  # [N]
    assert _bend_deg(top.statics.tip_pose) == pytest.approx(truth_deg, abs=0.06)  # [deg]
    assert _bend_deg(core.tip_pose) == pytest.approx(core_deg, abs=0.06)  # [deg]
    assert 100 * float(np.max(core.peak_strain)) == pytest.approx(core_pct, abs=0.06)  # [%]
    if loaded is not None:
        p = get_protocol(name)
        res = ccrobot.solve(ccrobot.load_robot(p.robot), top.tensions, tip_force=p.tip_force)
        assert _bend_deg(res.tip_pose) == pytest.approx(loaded[0], abs=0.06)  # [deg]
        assert 100 * float(np.max(res.peak_strain)) == pytest.approx(loaded[1], abs=0.06)


def test_top_of_plane_a_inside_the_operating_range():
    top, core = _top("A-0g")
    assert top.tensions[0] <= 9.5  # N, C1 (range top 9.5 N)
    assert not bool(np.any(core.strain_limit_exceeded))


def test_top_of_a_25g_core_strain_under_the_limit():
    top, core = _top("A-25g")
    assert top.tensions[0] <= 9.5  # N (4.95)
    assert 0.07 < float(np.max(core.peak_strain)) < core.strain_limit  # (0.078 < 0.08)
    assert not bool(np.any(core.strain_limit_exceeded))


def test_top_of_c_25g_segment_b_cable_at_the_range_top():
    top, core = _top("C-25g")
    t = top.tensions
    assert 0.8 * 4.3 <= t[1] <= 4.3  # N, C2 drives segment B (4.04)
    assert max(t[0], t[2]) <= 9.5  # N, A's cables (2.50, 2.48)
    assert not bool(np.any(core.strain_limit_exceeded))
