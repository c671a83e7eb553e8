"""The superelastic presets' documented numbers and the strain check (issue 9, part 5).

What is pinned here is a property of the presets (src/ccrobot/robot/presets/README.md): the
tip angle at the documented tensions, and that the documented operating range stays under the
material's recoverable strain (``[material] strain_limit``). The identities behind the fit
(the shape depends on tension / web depth only; a segment's tip angle is the sum of its beam
rotations in one plane, and each beam's peak strain is at least its rotation's uniform-
curvature strain) are tested against any web depth.
"""

from __future__ import annotations

import dataclasses
import json
import math
from importlib import resources

import numpy as np
import pytest

import ccrobot
from ccrobot.cli import main
from ccrobot.cli.solve import DEMO_TENSIONS
from ccrobot.robot import Material

MM = 1e-3
DEG = math.pi / 180
LIMIT = 0.08  # [-] the presets' strain_limit (8 %)

# The documented operating range (presets README): one cable pulled at a time, loading.
A_CABLES = (0, 2, 4, 6)  # C1, C3, C5, C7 drive segment A
B_CABLES = (1, 3, 5, 7)  # C2, C4, C6, C8 drive segment B (dual)
A_RANGE = 9.5  # [N] the paper's tension range
B_RANGE = 4.3  # [N] where segment B's worst cable reaches 8 % (4.38 N), rounded down
# the cable of each range that reaches the limit first (C3 bends the even beams, C4 the even
# beams of B: in those planes the first bending beam sits one ring further from the base)
A_WORST, B_WORST = 2, 3


def tip_angle(result):
    """Angle between the tip axis and the base axis [rad], shape (...,)."""
    return np.arccos(np.clip(result.tip_pose[..., 2, 2], -1.0, 1.0))


def one_cable(cable, tensions):
    """Tensions (..., 8) with ``tensions`` [N] on cable index ``cable``, 0 elsewhere."""
    tensions = np.asarray(tensions, dtype=float)
    t = np.zeros((*tensions.shape, 8))
    t[..., cable] = tensions
    return t


def with_segments(robot, **changes):
    """``robot`` with every segment's fields replaced by ``changes``."""
    segs = tuple(dataclasses.replace(s, **changes) for s in robot.segments)
    return dataclasses.replace(robot, segments=segs)


def preset_text(name):
    return resources.files("ccrobot.robot").joinpath(f"presets/{name}.toml").read_text()


# --------------------------------------------------------------------------------------
# The documented numbers of the presets
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "cable", "tension", "angle_deg", "peak_pct"),
    [
        # measured with these presets (README "What the superelastic presets do")
        ("single", 0, 1.0, 2.603, 0.204),
        ("single", 0, 3.0, 7.740, 0.612),
        ("single", 0, 5.0, 12.784, 1.021),
        ("single", 0, 7.0, 22.503, 2.020),
        ("single", 0, 9.5, 57.391, 6.951),  # C1 at the top of segment A's range
        ("single", 2, 9.5, 61.503, 7.970),  # C3 (bends the even beams): the fit point, < 8 %
        ("single", 1, 9.5, 27.308, 1.799),  # C2 between the planes bends both
        ("dual", 0, 9.5, 57.391, 6.951),  # segment B straight: the same as single
        ("dual", 2, 9.5, 61.503, 7.970),
        ("dual", 1, 1.0, 10.280, 0.453),
        ("dual", 1, 2.0, 20.147, 0.896),
        ("dual", 1, 3.0, 32.303, 1.598),
        ("dual", 1, 4.0, 62.435, 4.762),
        ("dual", 1, 4.3, 73.832, 6.085),  # C2 at the top of segment B's range
        ("dual", 3, 4.3, 79.240, 7.561),  # C4 (the worst B cable) at the top
    ],
)
def test_preset_tip_angle_and_peak_strain_at_documented_tensions(
    name, cable, tension, angle_deg, peak_pct
):
    res = ccrobot.solve(ccrobot.load_robot(name), one_cable(cable, tension))
    assert res.converged
    assert math.degrees(tip_angle(res)) == pytest.approx(angle_deg, abs=1e-3)  # [deg]
    assert 100 * res.peak_strain.max() == pytest.approx(peak_pct, abs=1e-3)  # [%]


def test_preset_root_lengths_are_the_finite_element_values():
    """model.md 6: an effective root length of 0.35-0.4 w per root reproduces the FE ring
    compliance (+60 % rotation compliance for w = 0.6 mm, +44 % for 0.4 mm, sharp corners):
    0.21 mm (0.35 w) for A, 0.15 mm (0.375 w) for B. The linear presets keep the paper's
    model (0)."""
    for name in ("single", "dual"):
        for seg in ccrobot.load_robot(name).segments:
            assert 0.35 - 1e-12 <= seg.root_length / seg.beam_thickness <= 0.4
            added = 2 * seg.root_length / seg.beam_height  # extra rotation compliance [-]
            assert added == pytest.approx({"A": 0.60, "B": 0.43}[seg.name], abs=0.01)
    for name in ("single-linear", "dual-linear"):
        assert all(s.root_length == 0.0 for s in ccrobot.load_robot(name).segments)


@pytest.mark.parametrize(
    ("name", "cables", "top", "worst"),
    [("single", A_CABLES, A_RANGE, A_WORST), ("dual", A_CABLES, A_RANGE, A_WORST),
     ("dual", B_CABLES, B_RANGE, B_WORST)],
)
def test_documented_operating_range_stays_under_the_strain_limit(name, cables, top, worst):
    """Every cable of the segment, 0 to the top of its range in 0.1 N steps (loading):
    converged, peak strain <= 8 %, never flagged; 0.1 N past the top the worst cable is
    flagged, so the documented range is the largest (to 0.1 N) the material recovers from."""
    robot = ccrobot.load_robot(name)
    assert robot.material.strain_limit == LIMIT
    tensions = np.linspace(0.0, top, int(round(top / 0.1)) + 1)
    for cable in cables:
        res = ccrobot.solve(robot, one_cable(cable, tensions))
        assert np.all(res.converged)
        assert np.all(res.peak_strain.max(axis=-1) <= LIMIT)
        assert not np.any(res.strain_limit_exceeded)
    past = ccrobot.solve(robot, one_cable(worst, top + 0.1))
    assert past.converged and past.strain_limit_exceeded


def test_demo_tensions_stay_under_the_strain_limit():
    """The demo's canonical tensions on the default robot, loading and (the paper's law)
    unloading: measured 2.37 % and 5.26 %."""
    robot = ccrobot.load_robot("dual")
    for unloading in (False, True):
        res = ccrobot.solve(robot, DEMO_TENSIONS, unloading=unloading)
        assert res.converged and not res.strain_limit_exceeded
        assert res.peak_strain.max() < LIMIT


# --------------------------------------------------------------------------------------
# Why the presets were refitted (issue 9, part 5): the numbers of the old fit
# --------------------------------------------------------------------------------------


def old_fit(robot):
    """The presets before issue 9: effective web depth 0.155 mm, no root compliance."""
    return with_segments(robot, beam_depth=0.155 * MM, root_length=0.0)


def test_the_old_fit_over_strains_the_material():
    """9.5 N on C1 bent segment A by 90 deg at 17.5 % peak strain (94.2 deg, 17.4 % with
    the mean moment of docs/model.md section 5); the demo reached 10.1 %."""
    res = ccrobot.solve(old_fit(ccrobot.load_robot("single")), one_cable(0, 9.5))
    assert math.degrees(tip_angle(res)) == pytest.approx(94.19, abs=0.01)  # [deg]
    assert res.peak_strain.max() == pytest.approx(0.1742, abs=1e-4)  # [-]
    assert res.strain_limit_exceeded
    demo = ccrobot.solve(old_fit(ccrobot.load_robot("dual")), DEMO_TENSIONS)
    assert demo.peak_strain.max() == pytest.approx(0.1010, abs=1e-4)  # [-]
    assert demo.strain_limit_exceeded


@pytest.mark.parametrize("depth_mm", [0.1, 0.155, 0.3, 0.7])
@pytest.mark.parametrize("law", ["superelastic", "linear"])
def test_shape_depends_on_tension_over_web_depth_only(depth_mm, law):
    """Every beam stiffness (E I, E A, kappa G A, the superelastic M(kappa)) is proportional
    to b and the cable loads to T, friction depends on the shape only: T and b scaled together
    give the same shape and strains, so no web depth reaches a tip angle at a lower strain."""
    robot = ccrobot.load_robot("single")
    if law == "linear":
        robot = dataclasses.replace(robot, material=Material(
            model="linear", E=robot.material.E, nu=robot.material.nu))
    ref = ccrobot.solve(with_segments(robot, beam_depth=0.155 * MM), one_cable(0, 6.0))
    T = 6.0 * depth_mm / 0.155  # [N] the same tension per web depth
    res = ccrobot.solve(with_segments(robot, beam_depth=depth_mm * MM), one_cable(0, T))
    assert ref.converged and res.converged
    np.testing.assert_allclose(res.state[:, 2], ref.state[:, 2], rtol=0, atol=1e-9)  # [rad]
    np.testing.assert_allclose(res.tip_position, ref.tip_position, rtol=0, atol=1e-12)  # [m]
    np.testing.assert_allclose(res.peak_strain, ref.peak_strain, rtol=1e-8, atol=0)  # [-]


@pytest.mark.parametrize("root_length_mm", [0.0, 0.21])
def test_ninety_degrees_over_six_beams_needs_the_uniform_curvature_strain(root_length_mm):
    """Bending in one plane, the tip angle is the sum of the six beam rotations of that plane
    (the other six stay straight), and each beam's peak strain is at least the strain of its
    rotation as a uniform arc, theta w / (2 (h + 2 dL)). So 90 deg needs at least
    15 deg w / (2 h) = 11.2 % with the paper's beam (dL = 0), 7.0 % with the FE root length,
    whatever the web depth or the material law; friction makes the proximal beams bend most, so
    the model needs more (16.6 % and 11.8 %)."""
    robot = with_segments(ccrobot.load_robot("single"), root_length=root_length_mm * MM)
    seg = robot.segments[0]
    h_eff = seg.beam_height + 2 * seg.root_length
    T = np.linspace(0.5, 15.0, 30)
    res = ccrobot.solve(robot, one_cable(0, T))
    assert np.all(res.converged)
    theta = res.state[..., 2]
    np.testing.assert_allclose(theta[:, 0::2].sum(axis=-1), tip_angle(res), atol=1e-12)
    assert np.all(np.abs(theta[:, 1::2]) < 1e-15)  # [rad] the y-z beams stay straight
    uniform = np.abs(theta) * seg.beam_thickness / (2 * h_eff)
    assert np.all(res.peak_strain >= uniform)  # measured min ratio 1.0001
    floor = (math.pi / 2 / 6) * seg.beam_thickness / (2 * h_eff)  # [-] at 90 deg
    assert floor == pytest.approx({0.0: 0.1122, 0.21: 0.0701}[root_length_mm], abs=1e-4)
    i90 = np.searchsorted(tip_angle(res), math.pi / 2)  # first case past 90 deg
    assert tip_angle(res)[i90] > math.pi / 2 and res.peak_strain[i90].max() > floor


# --------------------------------------------------------------------------------------
# The strain limit: robot-file key, unit, result flag, CLI warning
# --------------------------------------------------------------------------------------


def write(tmp_path, text):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_strain_limit_key_is_dimensionless_and_defaults_to_8_percent(tmp_path):
    text = preset_text("single")
    robot = ccrobot.load_robot(write(tmp_path, text.replace("strain_limit = 0.08",
                                                            "strain_limit = 0.065")))
    assert robot.material.strain_limit == 0.065  # [-] no unit conversion: 6.5 %
    without = "\n".join(line for line in text.splitlines()
                         if not line.startswith("strain_limit"))
    assert ccrobot.load_robot(write(tmp_path, without)).material.strain_limit == 0.08  # default
    for bad, match in (("8", r"strain_limit = 8.*fraction, not a percentage"),
                       ("0", r"strain_limit = 0.*must be > 0"),
                       ("-0.01", r"strain_limit = -0\.01"),
                       ("'8 %'", r"strain_limit = '8 %'.*finite number")):
        with pytest.raises(ValueError, match=match):
            ccrobot.load_robot(write(tmp_path, text.replace("strain_limit = 0.08",
                                                            f"strain_limit = {bad}")))


def test_a_non_default_strain_limit_changes_the_flag_not_the_solution(tmp_path):
    text = preset_text("single")
    strict = ccrobot.load_robot(write(tmp_path, text.replace("strain_limit = 0.08",
                                                             "strain_limit = 0.05")))
    default = ccrobot.load_robot("single")
    t = one_cable(2, 9.5)  # peak strain 7.98 %
    a, b = ccrobot.solve(default, t), ccrobot.solve(strict, t)
    assert a.strain_limit == 0.08 and b.strain_limit == 0.05
    assert not a.strain_limit_exceeded and b.strain_limit_exceeded
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.peak_strain, b.peak_strain)


def test_strain_limit_exceeded_is_per_load_case_for_fast_and_loop():
    """Batch shape (3, 4) -> flag shape (3, 4), equal to max over beams of peak > limit; the
    per-beam loop reference reports the same flag."""
    robot = ccrobot.load_robot("single")
    T = np.linspace(7.0, 11.0, 12).reshape(3, 4)
    res = ccrobot.solve(robot, one_cable(0, T))
    assert res.strain_limit_exceeded.shape == (3, 4)
    np.testing.assert_array_equal(res.strain_limit_exceeded,
                                  res.peak_strain.max(axis=-1) > LIMIT)
    assert res.strain_limit_exceeded.any() and not res.strain_limit_exceeded.all()
    loop = ccrobot.solve(robot, one_cable(0, [9.5, 10.0]), method="loop")
    np.testing.assert_array_equal(loop.strain_limit_exceeded, [False, True])
    assert ccrobot.solve(robot, one_cable(0, 9.5)).strain_limit_exceeded.shape == ()


def test_cli_warns_on_stderr_when_the_strain_limit_is_exceeded(capsys):
    assert main(["solve", "--robot", "single", "--tension", "C1=10", "--json"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["strain_limit_exceeded"] is True and summary["strain_limit"] == 0.08
    assert "warning: peak beam surface strain" in captured.err and "8.00 %" in captured.err
    assert main(["solve", "--robot", "single", "--tension", "C1=9.5"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "(limit 8.00 %)" in captured.out
