"""Ring contact: the rims of a closing notch as a unilateral contact (issue 9 part 2;
docs/model.md section 3).

Rims at 1.75 mm (the tube's outer radius), gap 0.7 mm (the beam height): a notch closes at
about h / r = 0.4 rad = 23 deg of beam rotation. References: no penetration, the equilibrium
of every distal free body (the rim force is internal to it), the closure angle.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import model_arrays
from statics.cases import (
    beam_tip_point,
    bending_frames,
    cable_node_loads,
    tensions,
    wrench_about,
)

TOL = 1e-10  # [m] solver tolerance times a beam length and more


@pytest.mark.parametrize("T2", [8.0, 10.0])
def test_no_penetration_on_dual(dual, T2):
    """C2 = 8 N and 10 N (5 and 6 N with the presets before the strain refit) pushed rings
    through each other; now the smallest gap is 0 and the closed notches are those of
    segment B's C2 bending plane, at about 23 deg."""
    res = ccrobot.solve(dual, tensions(C2=T2))
    assert res.converged
    assert res.min_ring_gap >= -TOL
    closed = np.nonzero(res.closed_notches)[0]
    assert closed.size >= 3 and np.all(closed >= 12) and np.all((closed - 12) % 2 == 1)
    np.testing.assert_allclose(res.ring_gap[closed], 0.0, atol=TOL)  # [m]
    # closed: the inner rim point of the distal ring lies on the proximal rim,
    # r sin|theta| = z - dL (1 + cos theta) - h + gap, h the model beam h + 2 dL: ~23 deg
    model = model_arrays(dual)
    th, z = np.abs(res.state[closed, 2]), res.state[closed, 1]
    dL = model.beam[closed, 4]
    h, gap = 0.7e-3, 0.7e-3  # [m] beam height, notch gap
    np.testing.assert_allclose(1.75e-3 * np.sin(th), z - dL * (1 + np.cos(th)) - h + gap,
                               atol=TOL)  # [m]
    assert np.all(np.abs(np.degrees(th) - 23.0) < 1.0)  # [deg]
    assert np.all(res.rim_force[~res.closed_notches] == 0.0)


def test_open_notches_are_untouched(dual):
    """Below closure the rims carry nothing and the gap is the geometric one."""
    res = ccrobot.solve(dual, tensions(C1=2.0, C2=2.0))
    assert res.converged and not res.closed_notches.any()
    assert res.min_ring_gap > 0.1e-3


def test_closed_notch_carries_the_extra_moment(dual):
    """From 8 N to 10 N on C2, a closed notch's beam keeps its rotation while its cut moment
    grows: the rims carry the difference; every distal free body is still in equilibrium
    (cut loads = sum of all loads distal of the cut)."""
    a, b = (ccrobot.solve(dual, tensions(C2=T)) for T in (8.0, 10.0))
    i = int(np.nonzero(a.closed_notches & b.closed_notches)[0][0])
    np.testing.assert_allclose(b.state[i, 2], a.state[i, 2], atol=2e-3)  # [rad]
    assert abs(b.beam_loads[i, 2]) > 1.1 * abs(a.beam_loads[i, 2])
    assert b.rim_force[i] > a.rim_force[i] > 0
    model = model_arrays(dual)
    loads = cable_node_loads(b, model)
    frames = bending_frames(dual, b)
    for k in range(dual.n_beams):
        W = wrench_about([ld for ld in loads if ld[0] >= k + 1], beam_tip_point(dual, b, k))
        R_B = frames[k]
        expected = [R_B[:, 0] @ W[:3], R_B[:, 2] @ W[:3], R_B[:, 1] @ W[3:]]
        np.testing.assert_allclose(b.beam_loads[k], expected, rtol=0,
                                   atol=1e-12 * np.abs(W).max())
    np.testing.assert_allclose(b.base_wrench[:3], wrench_about(loads, np.zeros(3))[:3],
                               atol=1e-11)  # [N]


def test_rims_fast_equals_loop(dual):
    kw = dict(tol=1e-12)
    fast = ccrobot.solve(dual, tensions(C2=8.0, C1=1.0), **kw)
    loop = ccrobot.solve(dual, tensions(C2=8.0, C1=1.0), method="loop", **kw)
    assert fast.converged and loop.converged and fast.closed_notches.any()
    np.testing.assert_allclose(fast.state, loop.state, atol=1e-9)  # [m, rad]


def test_rim_geometry_comes_from_the_robot(dual):
    """A wider notch gap (robot-file key ``notch_gap_mm``) lets the same load close nothing
    (C2 = 7 N closes four notches with the preset's gap)."""
    assert ccrobot.solve(dual, tensions(C2=7.0)).closed_notches.sum() == 4
    seg = [dataclasses.replace(s, notch_gap=1.2e-3) for s in dual.segments]
    wide = dataclasses.replace(dual, segments=tuple(seg))
    res = ccrobot.solve(wide, tensions(C2=7.0))
    assert res.converged and not res.closed_notches.any() and res.min_ring_gap > 0


@pytest.mark.parametrize(("T2", "closed"), [(5.0, 1), (5.5, 2), (7.0, 4), (8.0, 5), (10.0, 6)])
def test_closed_notches_per_tension(dual, T2, closed):
    """docs/model.md section 4: C2 = 5 N closes one notch, 5.5 N two, 7 N four, 8 N five,
    10 N six, each held at zero gap."""
    res = ccrobot.solve(dual, tensions(C2=T2))
    assert res.converged and res.closed_notches.sum() == closed
    assert abs(res.min_ring_gap) < 1e-13  # [m]
