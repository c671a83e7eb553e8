"""The normal-contact prior's lean (ccrobot.estimation.lean): the tangents of one shape
and the lean's growth with the tube's turn since the touch-down, capped by friction."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import NoiseModel
from ccrobot.estimation.geometry import backbone_frames_reference
from ccrobot.estimation.lean import lean_std_of_turn, prior_axis_of_touchdown, tangents_along
from ccrobot.statics import model_arrays


def test_tangents_of_one_shape_are_the_backbone_frames_axes(dual):
    """On rings, on beams, at the base and the tip of a bent shape: the tangent is the
    section frame's axis of the backbone frames (1e-12); on the straight robot, the base
    axis."""
    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 57)
    solver = ccrobot.Solver(dual)
    res = solver.solve(np.array([1.5, 3.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]))
    tips, bases = np.asarray(res.T_base_beam_tip), np.asarray(res.T_base_beam_base)

    class Batch:  # the one shape as a batch of 57 cases (the reference's input)
        T_base_beam_tip = np.broadcast_to(tips, (s.size, *tips.shape))
        T_base_beam_base = np.broadcast_to(bases, (s.size, *bases.shape))

    _, R = backbone_frames_reference(m, Batch, s)
    t = tangents_along(m, tips, bases, s)
    assert np.allclose(t, R[:, :, 2], atol=1e-12)
    assert t[-1, 2] < 0.9  # bent: the tip has turned (the test is not on a straight robot)
    straight = solver.solve(np.full(8, 0.3))
    t0 = tangents_along(
        m, np.asarray(straight.T_base_beam_tip), np.asarray(straight.T_base_beam_base), s
    )
    assert np.allclose(t0, [0.0, 0.0, 1.0], atol=1e-9)


def test_the_lean_grows_with_the_turn():
    nz = NoiseModel(tangent_model=0.03, contact_lean_onset=0.02, turn_model_rel=0.2)
    base = math.hypot(0.03, 0.02)
    turn = np.array([0.0, 0.05, 0.5, -0.5])  # rad
    sd = lean_std_of_turn(nz, turn)
    assert sd[0] == pytest.approx(base, rel=1e-12)  # touch-down: the onset and shape's error
    assert sd[2] == pytest.approx(math.hypot(base, 0.1), rel=1e-12)
    assert sd[1] < sd[2] and sd[3] == sd[2]
    with pytest.raises(ValueError, match="turn_model_rel"):
        NoiseModel(turn_model_rel=-0.1)


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_prior_axis_inside_and_outside_the_friction_cone():
    """The force of a body pushing along the touch-down normal n0: inside the friction cone
    of the current normal it is n0, normal to the touch-down tangent (the axis); outside,
    on the cone's edge nearest n0, normal to the axis, leaning mu along the tangent."""
    mu = 0.17
    nz = NoiseModel(friction_coefficient=mu)
    t0 = np.array([[0.0, 0.0, 1.0]] * 3)
    n0 = np.array([1.0, 0.0, 0.0])
    small, big = 0.1, 0.6  # rad: the tube turned toward n0's side by these, and sideways
    t1 = np.array(
        [[math.sin(small), 0.0, math.cos(small)], [-math.sin(big), 0.0, math.cos(big)],
         [0.0, math.sin(big), math.cos(big)]]
    )  # fmt: skip
    a = prior_axis_of_touchdown(nz, t0, t1, 0.3 * n0)
    assert np.allclose(a[0], t0[0])  # sticks: F = n0 is normal to the touch-down tangent
    # slips: the force on the cone's edge nearest n0
    n = _unit(n0 - (t1[1] @ n0) * t1[1])
    F = _unit(n + mu * np.sign(t1[1] @ n0) * t1[1])
    assert abs(a[1] @ F) < 1e-12 and np.linalg.norm(a[1]) == pytest.approx(1.0)
    assert abs(t1[1] @ F) == pytest.approx(mu / math.hypot(1, mu), rel=1e-12)
    assert np.allclose(a[2], t0[2])  # a sideways turn: n0 is still in the normal plane
    # no push direction across the touch-down tangent: the current tangent
    assert np.allclose(prior_axis_of_touchdown(nz, t0, t1, np.array([0, 0, 0.2])), t1)
