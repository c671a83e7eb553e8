"""The rod kernel takes the same argument types for one load case and for a batch, so it is
compiled once: numba types a read-only array (np.ascontiguousarray of a broadcast, for one
case) differently from a writeable one, which compiled the whole rod kernel a second time."""

from __future__ import annotations

import numpy as np

import ccrobot
from ccrobot.baselines._rod_batch import solve_batch
from ccrobot.baselines.rod import solve_rod


def test_one_case_and_a_batch_share_one_signature():
    robot = ccrobot.load_robot("single-linear")
    one = solve_rod(robot, {"C1": 1.0})
    before = set(solve_batch.signatures)
    assert len(before) >= 1
    t = np.zeros((3, 8))
    t[:, 0] = (1.0, 0.5, 0.2)
    batch = solve_rod(robot, t)
    frozen = np.zeros(8)
    frozen[0] = 1.0
    frozen.flags.writeable = False  # a read-only input makes no new type either
    again = solve_rod(robot, frozen)
    contact = solve_rod(
        robot, {"C1": 1.0}, contact=ccrobot.Contact([0.0, 0.01, 0.0], s=0.5 * robot.length)
    )
    assert set(solve_batch.signatures) == before
    assert bool(one.converged) and bool(np.all(batch.converged)) and bool(contact.converged)
    assert np.array_equal(one.tip_pose, again.tip_pose)
    # batch equals single (1e-12 m: the same element through the same compiled code)
    assert np.allclose(batch.tip_pose[0], one.tip_pose, atol=1e-12, rtol=0)
