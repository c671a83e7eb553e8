"""Contact loads and the tip load.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import (
    model_arrays,
)
from statics.cases import (
    GENERIC,
    assert_results_equal,
    beam_tip_point,
    bending_frames,
    contact_point,
    evaluate_at,
    tensions,
    with_mu,
)

# 13. Contact
# --------------------------------------------------------------------------------------


def test_contact_loads_exactly_the_beams_proximal_of_its_ring(single):
    """At one and the same state, adding a contact on ring 6 changes the cut loads of
    beams 1..6 by exactly (F_c, (q - P_tip) x F_c) in their bending frames and leaves beams
    7..12 unchanged bit for bit; the base wrench gains (F_c, q x F_c)."""
    model = model_arrays(single)
    t = GENERIC
    state = ccrobot.solve(single, t).state
    s = model.ring_start[6] + 0.45e-3  # [m] middle of ring 6
    force = np.array([0.1, -0.2, 0.05])  # [N]
    contact = ccrobot.Contact(force, s=s, theta=1.0)
    free = evaluate_at(single, state, t)
    touched = evaluate_at(single, state, t, contact=contact)
    np.testing.assert_array_equal(touched.state, free.state)
    r_c = single.outer_diameter / 2
    q = contact_point(free, model, 6, [r_c * math.cos(1.0), r_c * math.sin(1.0), 0.45e-3])
    np.testing.assert_array_equal(touched.beam_loads[6:], free.beam_loads[6:])
    frames = bending_frames(single, free)
    for i in range(6):
        M = np.cross(q - beam_tip_point(single, free, i), force)
        R_B = frames[i]
        delta = [R_B[:, 0] @ force, R_B[:, 2] @ force, R_B[:, 1] @ M]
        np.testing.assert_allclose(
            touched.beam_loads[i] - free.beam_loads[i], delta, rtol=0, atol=1e-14
        )  # [N, N m]
    np.testing.assert_allclose(
        touched.base_wrench - free.base_wrench, np.r_[force, np.cross(q, force)], rtol=0, atol=1e-14
    )


def test_frictionless_contact_leaves_the_distal_beams_alone(single):
    """mu = 0, C1 only, contact on ring 6 (where C1's spans start and end): the beams
    distal of ring 6 form a closed subsystem, so their states and cut loads at equilibrium
    do not change, while the proximal ones do. With friction the contact changes the
    proximal deflections, hence the distal tensions (capstan), and so the distal beams."""
    model = model_arrays(single)
    s = model.ring_start[6] + 0.45e-3
    contact = ccrobot.Contact([-0.3, 0.1, 0.0], s=s)
    robot = with_mu(single, 0.0)
    # tol 1e-14: the distal states agree to the solver's tolerance (1e-13 left 9e-14 rad)
    free = ccrobot.solve(robot, tensions(C1=4.0), tol=1e-14)
    touched = ccrobot.solve(robot, tensions(C1=4.0), contact=contact, tol=1e-14)
    np.testing.assert_allclose(touched.state[6:], free.state[6:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(touched.beam_loads[6:], free.beam_loads[6:], rtol=1e-10, atol=1e-16)
    assert np.abs(touched.state[:6, 2] - free.state[:6, 2]).max() > 1e-3  # [rad]
    free_mu = ccrobot.solve(single, tensions(C1=4.0), tol=1e-13)
    touched_mu = ccrobot.solve(single, tensions(C1=4.0), contact=contact, tol=1e-13)
    assert np.abs(touched_mu.state[6:, 2] - free_mu.state[6:, 2]).max() > 1e-6  # [rad]


def test_contact_at_the_tip_on_the_backbone_equals_tip_force(dual):
    force = [0.05, -0.1, 0.02]
    a = ccrobot.solve(
        dual, tensions(C1=3.0, C2=1.0), contact=ccrobot.Contact(force, s=dual.length, radius=0.0)
    )
    b = ccrobot.solve(dual, tensions(C1=3.0, C2=1.0), tip_force=force)
    assert_results_equal(a, b)


# --------------------------------------------------------------------------------------
def test_several_contacts(single):
    """A list of one contact equals the contact; two contacts load the base with both forces;
    more than MAX_CONTACTS is refused."""
    c1 = ccrobot.Contact(force=[0.0, 0.1, 0.0], s=0.010, theta=math.pi / 2)
    c2 = ccrobot.Contact(force=[-0.05, 0.0, 0.02], s=0.018, theta=0.0)
    t = tensions(C1=2.0)
    one = ccrobot.solve(single, t, contact=c1)
    listed = ccrobot.solve(single, t, contact=[c1])
    np.testing.assert_array_equal(one.state, listed.state)
    both = ccrobot.solve(single, t, contact=[c1, c2], tip_force=[0.0, 0.0, -0.1])
    assert both.converged
    # base force = span 0 of every cable pulling back along itself + all three external forces
    u0 = both.cable_points[:, 1] - both.cable_points[:, 0]
    u0 /= np.linalg.norm(u0, axis=1, keepdims=True)
    cables = -(both.span_tensions[:, :1] * u0).sum(axis=0)
    external = np.array(c1.force) + c2.force + [0.0, 0.0, -0.1]
    np.testing.assert_allclose(both.base_wrench[:3], cables + external, atol=1e-12)  # [N]
    with pytest.raises(ValueError, match="at most 4"):
        ccrobot.solve(single, t, contact=[c1] * 5)
