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


def test_top_of_plane_a_inside_the_operating_range():
    top, core = _top("A-0g")
    t = top.tensions
    assert 4.3 <= t[0] <= 4.65  # N, C1 (measured 4.47; range top 9.5 N)
    assert 3.1 <= t[1] <= 3.35 and 3.1 <= t[7] <= 3.35  # N, C2 = C8 (3.23)
    assert 51.0 <= _bend_deg(top.statics.tip_pose) <= 57.5  # deg, truth (54.3)
    assert 44.5 <= _bend_deg(core.tip_pose) <= 50.0  # deg, core (47.3; one cable at 9.5 N: 53)
    assert float(np.max(core.peak_strain)) < 0.065  # (0.057)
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
