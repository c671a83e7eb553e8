"""The Cosserat rod places a contact on a notch beam at its true arc length (the truth of the
probe protocol): lever arm, continuity across the ring faces, agreement with the core."""

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import solve_rod
from ccrobot.statics import Contact, cable_entry_directions, model_arrays


@pytest.fixture(scope="module")
def robot():
    return ccrobot.load_robot("single-linear")


def test_lever_arm_is_the_arc_length(robot):
    """A 1 mN side force on the straight robot (no tension): the base moment over the force
    is the contact's arc length (the point on the centreline, radius 0), on beams and rings,
    to 1 um; the nearer-ring rule would be off by up to half a notch (0.35 mm)."""
    m = model_arrays(robot)
    ends = m.ring_start + m.ring_length
    s = np.array(
        [
            ends[0] + 0.5 * (m.ring_start[1] - ends[0]),  # mid beam 1
            ends[3] + 0.25 * (m.ring_start[4] - ends[3]),  # a quarter into beam 4
            ends[5] + 0.9 * (m.ring_start[6] - ends[5]),
            m.ring_start[2] + 0.3 * m.ring_length[2],
        ]
    )  # inside a ring
    F = np.array([1e-3, 0.0, 0.0])
    t = np.zeros(8)
    for sc in s:
        res = solve_rod(robot, t, contact=Contact(F, s=float(sc), radius=0.0))
        assert res.converged
        w = np.asarray(res.sensed_wrench) - np.zeros(6)
        lever = w[4] / F[0]  # M_y = z F_x
        assert abs(lever - sc) < 1e-6, (sc, lever)  # m


def test_continuous_across_ring_faces(robot):
    """Moving the contact from inside ring k onto beam k (and from beam k into ring k + 1)
    by 1 nm changes the tip by < 1 % of what moving it across the whole beam does."""
    m = model_arrays(robot)
    k = 2
    a, b = m.ring_start[k] + m.ring_length[k], m.ring_start[k + 1]
    F = np.array([0.0, 0.3, 0.0])
    t = np.zeros(8)
    t[0] = 2.0

    def tip(sc):
        r = solve_rod(robot, t, contact=Contact(F, s=float(sc)), tol=1e-11)
        assert r.converged
        return r.tip_position

    across = np.linalg.norm(tip(b) - tip(a))
    assert across > 0
    assert np.linalg.norm(tip(a + 1e-9) - tip(a)) < 0.01 * across
    assert np.linalg.norm(tip(b - 1e-9) - tip(b)) < 0.01 * across


def test_on_beam_contact_against_the_core(robot):
    """Mid-beam contacts, 0.3 N: the rod's tip lies within 5 % of the tip's contact-induced
    displacement from the core (TBCM, consistent load) while the nearer-ring placements
    bracket it (the rod and the TBCM are different beam theories: 5 % covers them)."""
    m = model_arrays(robot)
    t = np.zeros(8)
    t[0] = 3.0
    free_rod = solve_rod(robot, t).tip_position
    free_core = ccrobot.solve(robot, t).tip_position
    for k in (0, 3, 4):
        a, b = m.ring_start[k] + m.ring_length[k], m.ring_start[k + 1]
        mid = 0.5 * (a + b)
        # the force across the beam's compliant direction (x or y: the notch orientation)
        F = max(
            (np.array([0.3, 0.0, 0.0]), np.array([0.0, 0.3, 0.0])),
            key=lambda f: np.linalg.norm(
                ccrobot.solve(robot, t, contact=Contact(f, s=mid)).tip_position - free_core
            ),
        )
        rod = solve_rod(robot, t, contact=Contact(F, s=mid)).tip_position - free_rod
        core = ccrobot.solve(robot, t, contact=Contact(F, s=mid)).tip_position - free_core
        assert np.linalg.norm(rod - core) < 0.05 * np.linalg.norm(core)
        lo = solve_rod(robot, t, contact=Contact(F, s=a)).tip_position - free_rod
        hi = solve_rod(robot, t, contact=Contact(F, s=b)).tip_position - free_rod
        j = int(np.argmax(np.abs(F)))
        assert min(lo[j], hi[j]) < rod[j] < max(lo[j], hi[j])


def test_entry_directions_unchanged(robot):
    assert cable_entry_directions(robot).shape == (8, 3)
