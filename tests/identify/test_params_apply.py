"""apply_parameters against the robot-file meaning of each parameter (docs/identify.md's
table), written out by hand: an independent reference, not the fit's own forward model."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot import load_robot
from ccrobot.identify.params import apply_parameters, parameters_from_names


@pytest.mark.parametrize("kind, beams", [("thickness_odd", slice(0, None, 2)),
                                          ("thickness_even", slice(1, None, 2))])  # fmt: skip
def test_odd_and_even_factors_reach_beams_1_3_5_and_2_4_6(kind, beams):
    """thickness_odd scales beams 1, 3, 5, ... (indices 0, 2, 4: the local x-z plane),
    thickness_even beams 2, 4, 6, ...; the other beams keep their factor 1."""
    robot = load_robot("dual")
    params = parameters_from_names(robot, [f"{kind}:A"])
    out = apply_parameters(robot, params, [1.1])
    f = np.asarray(out.segments[0].beam_thickness_factors)
    expected = np.ones(robot.segments[0].n_beams)
    expected[beams] = 1.1
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-15)
    assert not out.segments[1].beam_thickness_factors  # segment B untouched


def test_root_length_and_depth_are_relative_to_their_own_scales():
    """root_length is dL / w (the beam thickness), beam_depth b / b0."""
    robot = load_robot("dual")
    params = parameters_from_names(robot, ["root_length:B", "beam_depth:A"])
    out = apply_parameters(robot, params, [0.5, 1.2])
    w_b, b_a = robot.segments[1].beam_thickness, robot.segments[0].beam_depth
    assert out.segments[1].root_length == pytest.approx(0.5 * w_b, rel=1e-12)  # m
    assert out.segments[0].beam_depth == pytest.approx(1.2 * b_a, rel=1e-12)  # m
    assert out.segments[0].root_length == robot.segments[0].root_length
