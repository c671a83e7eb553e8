"""The truth rod has rims (docs/baselines.md), but no notch of the bench's sessions comes near
closing: the truth of Table 2, identification and perception is the rod's without rims, bit
for bit (a case whose notches all stay open is solved exactly as before). Pinned at the top
and the middle of every stroke (2 truth knots per stroke: the most bent states), seed 0."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ccrobot.twin.actuation import Drive
from ccrobot.twin.protocols import get_protocol, solve_truth_trajectory
from ccrobot.twin.truth import make_truth

# smallest truth rim gap over the knots [um] (docs/twin.md section 2), to 1 um
SMALLEST_GAP_UM = {
    "A-0g": 308.0,
    "A-25g": 354.8,
    "B-0g": 283.4,
    "B-25g": 320.2,
    "C-0g": 535.5,
    "C-25g": 426.8,
    "contact": 469.4,
}


@pytest.mark.parametrize("name", list(SMALLEST_GAP_UM))
def test_no_notch_closes_on_the_bench(name):
    p = dataclasses.replace(get_protocol(name), knots_per_stroke=2)
    truth = make_truth(p.robot, seed=0, gravity=p.gravity)
    traj = solve_truth_trajectory(p, truth, Drive())
    converged = [a.statics for a in traj.results if a.converged]
    assert len(converged) >= len(traj.results) - 1
    gaps = np.array([float(s.min_ring_gap) for s in converged])
    assert not any(bool(np.any(s.closed_notches)) for s in converged)
    assert gaps.min() * 1e6 == pytest.approx(SMALLEST_GAP_UM[name], abs=1.0)
