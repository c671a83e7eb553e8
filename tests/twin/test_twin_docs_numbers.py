"""The simulated bench's documented parameters (docs/twin.md sections 1-3, the truth module
table), pinned at the precision the docs state them, and the identities of the lumped body
weight. No solve here: every number is a property of the description.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.twin.actuation import Drive
from ccrobot.twin.sensors import EncoderSpec, Nano17Spec, TrackerSpec
from ccrobot.twin.truth import ROOT_FACTOR, THICKNESS_SPREAD, body_mass, make_truth
from ccrobot.units import G

MM = 1e-3


@pytest.mark.parametrize(("name", "grams"), [("single", 0.284), ("dual", 0.563)])
def test_body_mass_is_the_documented_one(name, grams):
    """docs/twin.md: 0.284 g single, 0.563 g dual (NiTi 6450 kg/m^3, 0.35 mm wall; full tube
    over the rings, two webs over the beams); the truth robot's mass is the preset's (the
    thickness spread is not in the mass)."""
    robot = ccrobot.load_robot(name)
    assert body_mass(robot) * 1e3 == pytest.approx(grams, abs=0.0005)  # [g]
    assert make_truth(name).mass == pytest.approx(body_mass(robot), rel=1e-12)


def test_body_mass_from_the_geometry_by_hand():
    """The same mass by hand for ``single``: the ring tube section over the 12 rings, the gap
    and the tip cap, plus 2 webs (0.35 mm deep, w thick, h long) per beam."""
    r = ccrobot.load_robot("single")
    seg = r.segments[0]
    Do, t = r.outer_diameter, 0.35e-3
    tube = math.pi / 4 * (Do**2 - (Do - 2 * t) ** 2)  # [m^2]
    v = tube * (r.tip_cap_length + seg.gap + seg.n_beams * seg.ring_length)
    v += seg.n_beams * 2 * (t * seg.beam_thickness * seg.beam_height)
    assert body_mass(r) == pytest.approx(6450.0 * v, rel=1e-12)  # [kg]


@pytest.mark.parametrize("gravity", [(-1.0, 0.0, 0.0), (0.0, 0.6, -0.8)])
def test_lumped_body_weight_acts_along_gravity_with_the_uniform_loads_moments(gravity):
    """3/4 of the weight at L/3 and 1/4 at the tip: the total force is m g along gravity, its
    moment about the base is that of a uniform load (W L / 2) and about mid-length that of the
    distal half (W / 2 * L / 4 = W L / 8)."""
    truth = make_truth("single", gravity=gravity)
    contact, tip = truth.body_loads()
    g = np.asarray(gravity) / np.linalg.norm(gravity)
    W = truth.mass * G
    F_c = np.asarray(contact.force)
    np.testing.assert_allclose(F_c + tip, W * g, rtol=1e-12)  # [N] along gravity, m g
    assert np.dot(F_c, g) > 0 and np.dot(tip, g) > 0  # both parts pull along gravity
    L = truth.robot.length
    s_c = float(contact.s)
    assert s_c * np.linalg.norm(F_c) + L * np.linalg.norm(tip) == pytest.approx(
        W * L / 2, rel=1e-12
    )
    arm = max(s_c - L / 2, 0.0) * np.linalg.norm(F_c) + (L / 2) * np.linalg.norm(tip)
    assert arm == pytest.approx(W * L / 8, rel=1e-12)  # [N m] about mid-length
    assert float(contact.radius) == 0.0  # on the backbone


def test_no_gravity_or_no_body_weight_gives_no_body_load():
    assert make_truth("single").body_loads()[0] is None
    assert make_truth("single", gravity=(-1, 0, 0), with_body_weight=False).body_loads()[0] is None


def test_truth_robot_parameters_are_the_documented_ones():
    """Root compliance 0.375 w per root (0.225 mm for A, 0.15 mm for B), a 2 % thickness
    spread clipped at 3 sigma, the preset's web depth."""
    assert ROOT_FACTOR == 0.375 and THICKNESS_SPREAD == 0.02
    preset = ccrobot.load_robot("dual")
    truth = make_truth("dual", seed=3)
    for seg, ref, dl_mm in zip(truth.robot.segments, preset.segments, (0.225, 0.15), strict=True):
        assert seg.root_length == pytest.approx(dl_mm * MM, rel=1e-12)
        assert seg.beam_depth == ref.beam_depth
        f = np.asarray(seg.beam_thickness_factors)
        assert f.shape == (seg.n_beams,) and np.all(np.abs(f - 1) <= 3 * 0.02 + 1e-15)
        assert np.std(f) == pytest.approx(0.02, rel=0.6)  # 12 draws of N(1, 2 %)


def test_drive_numbers_are_the_documented_ones():
    """docs/twin.md section 1: pretension 0.3 N; 0.27 mm rope at 100 GPa: EA = 5.7 kN; 300 mm
    free length; 0.41 mm/N lumped: 0.46 mm/N from capstan to base in all."""
    d = Drive()
    assert d.pretension == 0.3 and d.free_length == 0.30 and d.compliance == 0.41e-3
    assert d.EA == pytest.approx(100e9 * math.pi / 4 * 0.27e-3**2, rel=1e-12)  # [N]
    assert d.EA / 1e3 == pytest.approx(5.7, abs=0.05)  # [kN]
    assert d.proximal_compliance * 1e3 == pytest.approx(0.46, abs=0.005)  # [mm/N]
    assert d.proximal_compliance == pytest.approx(0.30 / d.EA + 0.41e-3, rel=1e-12)
    # 4.5 N (the top of A-0g) stretches the proximal cable by 2.1 mm (the docs' 1.9 mm of the
    # 3.2 mm travel is the stretch above the 0.3 N pretension: 4.2 N x 0.46 mm/N)
    assert (4.5 - 0.3) * d.proximal_compliance * 1e3 == pytest.approx(1.9, abs=0.05)  # [mm]


def test_sensor_numbers_are_the_documented_ones():
    """Encoder 2048 counts/rev, 12:1, 4 mm capstan: 1.02 um of cable per count; Nano17
    SI-12-0.12: range 12 / 12 / 17 N and 120 N mm, resolution 1/320 N and 1/64 N mm; tracker
    0.10 mm and 0.10 deg RMS per axis."""
    enc = EncoderSpec()
    assert enc.resolution * 1e6 == pytest.approx(1.02, abs=0.005)  # [um]
    ft = Nano17Spec()
    np.testing.assert_array_equal(ft.range, [12.0, 12.0, 17.0, 0.120, 0.120, 0.120])  # N, N m
    np.testing.assert_allclose(ft.resolution, [1 / 320] * 3 + [1 / 64 * 1e-3] * 3, rtol=1e-15)
    tr = TrackerSpec()
    assert tr.position_noise == pytest.approx(0.10e-3) and tr.orientation_noise == pytest.approx(
        math.radians(0.10)
    )
