"""The numbers of the presets README (src/ccrobot/robot/presets/README.md) that
tests/robot/test_presets.py does not pin yet: the tension and tip angle at the strain limit,
the angle at the limit against the root length and the limit, the fitted web depth, the
unloading thresholds, the demo, segment B's relative compliance. Each at the precision the
README states it (a figure given to 0.1 is pinned to +-0.05, and so on).

Fact 1 of the README (the shape depends on tension / web depth only, tested in
test_presets.py) turns each depth question into a tension question: the depth at which a
cable at 9.5 N reaches the limit is b * 9.5 N / T_limit, T_limit the tension at which the
preset's depth b reaches it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ccrobot
from ccrobot.cli.solve import DEMO_TENSIONS

MM = 1e-3


def one_cable(cable, tension):
    t = np.zeros(8)
    t[cable] = tension
    return t


def tip_deg(res):
    return math.degrees(math.acos(min(1.0, max(-1.0, float(res.tip_pose[2, 2])))))


def with_root(robot, root_mm):
    segs = tuple(dataclasses.replace(s, root_length=root_mm * MM) for s in robot.segments)
    return dataclasses.replace(robot, segments=segs)


def tension_at_strain(robot, cable, limit, unloading=False, hi=12.0):
    """The tension [N] on one cable at which the peak strain reaches ``limit`` (to 1e-6 N)."""
    from scipy.optimize import brentq

    def gap(T):
        res = ccrobot.solve(robot, one_cable(cable, T), unloading=unloading)
        assert res.converged
        return float(res.peak_strain.max()) - limit

    return brentq(gap, 0.5, hi, xtol=1e-6)


@pytest.mark.parametrize(
    ("name", "cable", "T_limit", "angle"),
    [
        ("single", 0, 9.96, 64.6),
        ("single", 2, 9.51, 61.7),
        ("dual", 1, 4.75, 90.5),
        ("dual", 3, 4.38, 82.4),
    ],
)
def test_tension_and_tip_angle_at_the_strain_limit(name, cable, T_limit, angle):
    """README operating-range table, last column: "tension at 8 %" (0.01 N, 0.1 deg)."""
    robot = ccrobot.load_robot(name)
    T = tension_at_strain(robot, cable, 0.08, hi=12.0 if name == "single" else 6.0)
    assert T == pytest.approx(T_limit, abs=0.005)  # [N]
    assert tip_deg(ccrobot.solve(robot, one_cable(cable, T))) == pytest.approx(angle, abs=0.05)


def test_fitted_web_depth():
    """Exact depth 0.2257 mm (C3 reaches 8 % at 9.5 N), 0.2156 mm for a C1-only fit, and
    0.2151-0.2182 mm for dL = 0.24 ... 0 (C1): b * 9.5 / T_limit; the file's 0.226 mm is the
    exact depth rounded up to 0.001 mm."""
    robot = ccrobot.load_robot("single")
    b = robot.segments[0].beam_depth / MM  # [mm] 0.226
    assert b * 9.5 / tension_at_strain(robot, 2, 0.08) == pytest.approx(0.2257, abs=5e-5)
    assert b * 9.5 / tension_at_strain(robot, 0, 0.08) == pytest.approx(0.2156, abs=5e-5)
    lo = b * 9.5 / tension_at_strain(with_root(robot, 0.24), 0, 0.08)
    hi = b * 9.5 / tension_at_strain(with_root(robot, 0.0), 0, 0.08)
    assert (lo, hi) == (pytest.approx(0.2151, abs=5e-5), pytest.approx(0.2182, abs=5e-5))


@pytest.mark.parametrize(
    ("root_mm", "limit", "angle"),
    [
        (0.0, 0.08, 47.0),
        (0.18, 0.08, 62.4),
        (0.21, 0.08, 64.6),
        (0.24, 0.08, 66.7),
        (0.21, 0.07, 57.7),
        (0.21, 0.06, 50.8),
    ],
)
def test_angle_at_the_strain_limit_depends_on_root_length_and_limit(root_mm, limit, angle):
    """README: 47.0 deg with dL = 0, 62.4 / 64.6 / 66.7 deg for dL = 0.18 / 0.21 / 0.24 mm;
    with strain_limit 0.07 or 0.06, 57.7 or 50.8 deg (all C1)."""
    robot = with_root(ccrobot.load_robot("single"), root_mm)
    T = tension_at_strain(robot, 0, limit)
    assert tip_deg(ccrobot.solve(robot, one_cable(0, T))) == pytest.approx(angle, abs=0.05)


def test_ninety_degrees_in_the_model_with_friction():
    """README fact 2: with friction the model needs 16.6 % at 90 deg with dL = 0 and 11.8 %
    with dL = 0.21 mm (C1), whatever the web depth."""
    from scipy.optimize import brentq

    for root_mm, strain in ((0.0, 0.166), (0.21, 0.118)):
        robot = with_root(ccrobot.load_robot("single"), root_mm)

        def gap(T, robot=robot):
            return tip_deg(ccrobot.solve(robot, one_cable(0, T))) - 90.0

        res = ccrobot.solve(robot, one_cable(0, brentq(gap, 5.0, 16.0, xtol=1e-6)))
        assert float(res.peak_strain.max()) == pytest.approx(strain, abs=5e-4)  # [-]


def test_unloading_thresholds():
    """README: the paper's unloading law exceeds 8 % from 7.43 N on a segment-A cable (C1;
    7.68 N on C3) and 3.09 N on a segment-B cable (C2; 3.13 N on C4); single, C1 = 9.5 N
    unloading: 135 deg, 13.8 % (flagged: past the limit). (Before the mean moment took the
    compression's arm, 7.57 / 7.81 / 3.16 / 3.19 N and 129 deg, 15.6 %.) (Before issue 10 the README said 7.75 and 3.25 N, the first
    levels past the limit on a 0.25 N grid, and 177 deg, 33 %, measured before ring contact
    and friction with memory.)"""
    single, dual = ccrobot.load_robot("single"), ccrobot.load_robot("dual")
    for robot, cable, hi, T in (
        (single, 0, 9.0, 7.43),
        (single, 2, 9.0, 7.68),
        (dual, 1, 5.0, 3.09),
        (dual, 3, 5.0, 3.13),
    ):
        assert tension_at_strain(robot, cable, 0.08, unloading=True, hi=hi) == pytest.approx(
            T, abs=0.005
        )  # [N]
    res = ccrobot.solve(single, one_cable(0, 9.5), unloading=True)
    assert res.converged and res.strain_limit_exceeded
    assert tip_deg(res) == pytest.approx(135, abs=0.5)  # [deg]
    assert 100 * float(res.peak_strain.max()) == pytest.approx(13.8, abs=0.05)  # [%]


def test_demo_tensions():
    """README: the demo's tensions (C1 6 N, C2 2.5 N, others 0.3 N): 38.9 deg, 2.32 %
    loading; 78.8 deg, 6.30 % unloading."""
    assert DEMO_TENSIONS == {"C1": 6.0, "C2": 2.5, **{f"C{k}": 0.3 for k in range(3, 9)}}
    robot = ccrobot.load_robot("dual")
    for unloading, angle, pct in ((False, 38.9, 2.32), (True, 78.8, 6.30)):
        res = ccrobot.solve(robot, DEMO_TENSIONS, unloading=unloading)
        assert tip_deg(res) == pytest.approx(angle, abs=0.05)
        assert 100 * float(res.peak_strain.max()) == pytest.approx(pct, abs=0.005)


@pytest.mark.parametrize(("tension", "angle"), [(1.0, 2.6), (3.0, 7.8), (5.0, 12.9), (7.0, 23.1)])
def test_c3_row_of_the_table(tension, angle):
    """README "What the superelastic presets do", row `single`, C3 (the C1 row and 9.5 N are
    in test_presets.py)."""
    res = ccrobot.solve(ccrobot.load_robot("single"), one_cable(2, tension))
    assert tip_deg(res) == pytest.approx(angle, abs=0.05)


def test_segment_b_is_three_times_as_compliant_as_a():
    """(h + 2 dL) / w^3: 3.0x; w^3 alone: 3.4x (the README's reasoning, from the preset)."""
    a, b = ccrobot.load_robot("dual").segments
    ratio = ((b.beam_height + 2 * b.root_length) / b.beam_thickness**3) / (
        (a.beam_height + 2 * a.root_length) / a.beam_thickness**3
    )
    assert ratio == pytest.approx(3.0, abs=0.05)
    assert (a.beam_thickness / b.beam_thickness) ** 3 == pytest.approx(3.4, abs=0.05)
