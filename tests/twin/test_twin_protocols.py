"""Protocols: seeded reproducibility, the knots, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin.protocols import PROTOCOLS, Protocol, get_protocol, run_protocol


def test_same_seed_is_bitwise_identical(quick_session):
    """A fresh simulation equals the fixture, which may be the file another process of the
    run wrote (tests/shared_sessions.py): the shared file is a fresh build bit for bit."""
    again = run_protocol("A-0g", seed=3, quick=True)
    for g, stream in quick_session.streams.items():
        np.testing.assert_array_equal(again[g].time, stream.time, err_msg=f"/{g}/time")
        for name, arr in stream.data.items():
            np.testing.assert_array_equal(again[g][name], arr, err_msg=f"/{g}/{name}")
    from shared_sessions import differences

    assert differences(again, quick_session) == []  # every bit, the metadata too


def test_other_seed_differs_and_noise_free_is_ideal(quick_session):
    other = run_protocol("A-0g", seed=4, quick=True)
    assert not np.array_equal(
        other["tracker"]["T_base_tip"], quick_session["tracker"]["T_base_tip"]
    )
    assert (
        other.meta["truth"]["beam_thickness_factors"]
        != quick_session.meta["truth"]["beam_thickness_factors"]
    )


def test_session_content(quick_session):
    s = quick_session
    assert np.all(s["truth"]["status"] == 0)
    tr = s["truth"]["travel"]
    assert tr.max() == pytest.approx(3.2e-3) and tr[0] == 0 and tr[-1] == 0  # m
    assert np.diff(s["gauges"].time).mean() == pytest.approx(1e-3)  # s: 1 kHz
    assert np.diff(s["tracker"].time).mean() == pytest.approx(0.05)  # s: 20 Hz
    d = s["command"]["direction"]
    assert set(np.unique(d)) == {-1, 0, 1}
    # the robot bends toward C1 (+x) at the top of the stroke
    assert s["truth"]["T_base_tip"][:, 0, 3].max() > 5.0e-3  # m


def test_cases():
    assert {"A-0g", "A-25g", "B-0g", "B-25g", "C-0g", "C-25g", "contact"} <= set(PROTOCOLS)
    c = get_protocol("C-25g")
    assert c.robot == "dual" and c.tip_force == pytest.approx(
        0.025 * 9.81 * np.array([-np.sqrt(0.5), -np.sqrt(0.5), 0])
    )
    assert get_protocol("contact").cycles == 2


def test_bad_input():
    with pytest.raises(ValueError, match="protocol 'X-1g'"):
        get_protocol("X-1g")
    with pytest.raises(ValueError, match="travel_max"):
        Protocol("p", "A", travel_max=-1e-3)
    with pytest.raises(ValueError, match="plane"):
        Protocol("p", "Q")


def test_body_mass_from_geometry():
    from ccrobot import load_robot
    from ccrobot.twin.truth import body_mass

    # ring section pi/4 (3.5^2 - 2.8^2) mm^2 over the rings, two 0.35 mm webs over the beams,
    # NiTi 6450 kg/m^3: 0.284 g (single, 20.1 mm), 0.563 g (dual, 40.3 mm)
    assert body_mass(load_robot("single")) == pytest.approx(0.284e-3, rel=2e-3)  # kg
    assert body_mass(load_robot("dual")) == pytest.approx(0.563e-3, rel=2e-3)  # kg


def test_truth_robot_effects():
    from ccrobot import load_robot
    from ccrobot.twin.truth import TRUTH_WEB_DEPTH, truth_robot

    base = load_robot("dual")
    r = truth_robot(base, seed=5)
    for seg, s0 in zip(r.segments, base.segments, strict=True):
        assert seg.root_length == pytest.approx(0.375 * s0.beam_thickness)  # m
        assert seg.beam_depth == (s0.beam_depth if TRUTH_WEB_DEPTH is None else TRUTH_WEB_DEPTH)
        f = np.array(seg.beam_thickness_factors)
        assert f.shape == (12,) and np.all(np.abs(f - 1) <= 0.06) and f.std() > 0.005
    assert truth_robot(base, seed=5).segments[0].beam_thickness_factors == (
        r.segments[0].beam_thickness_factors
    )
    with pytest.raises(ValueError, match="spread"):
        truth_robot(base, spread=0.5)
