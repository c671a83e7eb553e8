"""Actuation space: tensions -> displacement -> tensions round trips, slack, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.twin.actuation import (
    Drive,
    cable_displacement_from_travel,
    displacement_from_tensions,
    home_state,
    solve_actuation,
)
from ccrobot.twin.truth import make_truth


@pytest.fixture(scope="module")
def single():
    return ccrobot.load_robot("single")


def test_home_is_zero_displacement(single):
    d = Drive()
    u, _ = displacement_from_tensions(single, np.full(8, d.pretension), d)
    np.testing.assert_allclose(u, 0.0, atol=1e-12)  # m


def test_round_trip_tension_displacement_tension(single):
    d = Drive()
    home = home_state(single, d)
    t_true = np.array([3.0, 2.0, 0.6, 0.4, 0.5, 0.4, 0.6, 2.0])
    u, _ = displacement_from_tensions(single, t_true, d, home=home)
    a = solve_actuation(single, u, d, home=home, tol=1e-9)
    assert a.converged
    np.testing.assert_allclose(a.tensions, t_true, atol=1e-4)  # N
    u2, _ = displacement_from_tensions(single, a.tensions, d, home=home)
    np.testing.assert_allclose(u2, u, atol=1e-9)  # m


def test_round_trip_displacement_tension_displacement_with_slack(single):
    d = Drive()
    home = home_state(single, d)
    u = cable_displacement_from_travel([1.5e-3, 1.0e-3, 0.0, -1.0e-3])
    a = solve_actuation(single, u, d, home=home)
    assert a.converged
    assert a.slack[4] and a.tensions[4] == 0.0  # C5 paid out: slack
    u2, _ = displacement_from_tensions(single, a.tensions, d, home=home)
    taut = ~a.slack
    np.testing.assert_allclose(u2[taut], u[taut], atol=1e-6)  # m (the solve's tol: 1 um)
    assert np.all(u[~taut] <= u2[~taut] + 1e-6)  # slack: commanded below the taut threshold


def test_pulling_a_cable_in_raises_its_tension_and_bends_toward_it(single):
    d = Drive()
    home = home_state(single, d)
    prev = d.pretension
    for travel in (0.5e-3, 1.0e-3):
        a = solve_actuation(single, cable_displacement_from_travel([travel, 0, 0, 0]), d, home=home)
        assert a.converged and a.tensions[0] > prev
        prev = a.tensions[0]
    assert a.statics.tip_position[0] > 0  # toward C1 (+x)


def test_truth_rod_round_trip():
    truth = make_truth("single", gravity=(-1, 0, 0), spread=0.0)
    d = Drive()
    home = home_state(truth.robot, d, truth.solver)
    u = cable_displacement_from_travel(1.0e-3 * np.array([1, 0.707, 0, -0.707]))
    a = solve_actuation(truth.robot, u, d, solver=truth.solver, home=home)
    assert a.converged and a.statics.info["model"] == "rod"
    u2, _ = displacement_from_tensions(truth.robot, a.tensions, d, solver=truth.solver, home=home)
    np.testing.assert_allclose(u2[~a.slack], u[~a.slack], atol=1e-6)  # m


def test_drive_numbers():
    d = Drive()
    assert d.EA == pytest.approx(100e9 * np.pi / 4 * 0.27e-3**2)  # N
    assert d.proximal_compliance == pytest.approx(0.30 / d.EA + 0.41e-3)  # m/N


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"pretension": -1.0}, "pretension"),
        ({"free_length": 0.0}, "free_length"),
        ({"compliance": -1e-3}, "compliance"),
    ],
)
def test_bad_drive(kw, field):
    with pytest.raises(ValueError, match=field):
        Drive(**kw)


def test_bad_travel_and_displacement(single):
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        cable_displacement_from_travel([1e-3, 0, 0])
    with pytest.raises(ValueError, match=r"\(8,\)"):
        solve_actuation(single, np.zeros(4))
