"""Capstan friction with memory in the core (issue 9 part 3; docs/model.md section 2).

References: the paper's laws at the extremes of the memory (a cable that slipped everywhere
is the loading law), the friction cone at every node of the solved state, a stroke's
hysteresis loop, sticking on a small reversal, fast == loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import Status, model_arrays
from statics.cases import deflection_sums, tensions


def _bend_deg(res):
    """Tip bending angle [deg] in the x-z plane."""
    R = res.tip_pose[:3, :3]
    return math.degrees(math.atan2(R[0, 2], R[2, 2]))


def _stroke(robot, t_max, n=29):
    """Load from 0 to ``t_max`` and back in n steps each, every solve with previous = last."""
    levels = np.r_[np.linspace(0.0, 1.0, n), np.linspace(1.0, 0.0, n)[1:]]
    out, prev = [], None
    for lam in levels:
        res = ccrobot.solve(robot, lam * t_max, previous=prev)
        out.append(res)
        prev = res
    return levels, out


def test_no_memory_is_the_loading_law(single):
    """previous with NaN span tensions (no memory anywhere) is the paper's loading law."""
    t = tensions(C1=4.0)
    ref = ccrobot.solve(single, t)
    nan = np.full_like(ref.span_tensions, np.nan)
    res = ccrobot.solve(single, t, previous=nan)
    assert res.converged
    np.testing.assert_allclose(res.state, ref.state, atol=1e-12)  # [m, rad]


def test_after_pulling_in_the_memory_law_is_the_loading_law(single):
    """From a loaded state, pulling further slips every span: the loading law's result (to
    the solver tolerance: both solved to 1e-12, the default 1e-8 would leave 1e-8 between
    two iterates of the same fixed point)."""
    prev = ccrobot.solve(single, tensions(C1=4.0), tol=1e-12)
    res = ccrobot.solve(single, tensions(C1=4.5), previous=prev, tol=1e-12)
    ref = ccrobot.solve(single, tensions(C1=4.5), tol=1e-12)
    assert res.converged
    np.testing.assert_allclose(res.state, ref.state, atol=1e-9)  # [m, rad]


def test_single_stroke_gives_a_bounded_hysteresis_loop(single):
    """single, C1 0 -> 9.5 -> 0 N (the top of the documented range): the paper's unloading
    law at 9.5 N bends the robot far past the loading equilibrium (57 deg -> 135 deg);
    with memory the release starts where the loading ended, stays above the loading curve
    (a hysteresis loop up to 18.9 deg wide), never exceeds the 9.5 N shape and returns to
    straight."""
    t = tensions(C1=9.5)
    levels, path = _stroke(single, t)
    assert all(r.converged for r in path)
    angle = np.array([_bend_deg(r) for r in path])
    n = (len(levels) + 1) // 2
    up, down = angle[:n], angle[n - 1:][::-1]
    assert 57.3 < up[-1] < 57.5  # [deg] the loading equilibrium at 9.5 N: 57.4
    assert _bend_deg(ccrobot.solve(single, t, unloading=True)) > 100.0  # the paper's law
    assert np.all(down >= up - 1e-9)  # a loop, 18.9 deg wide
    assert (down - up).max() == pytest.approx(18.9, abs=0.05)  # [deg]
    assert down.max() <= up[-1] + 1e-9 and np.all(np.diff(angle[n - 1:]) <= 1e-9)
    assert abs(angle[-1]) < 1e-9


def test_small_reversal_sticks(single):
    """Easing off 9.5 -> 9.25 N after loading: the spans up to the first channel (straight
    entry, no deflection: no friction to hold them) follow the drive; every span distal of
    it sticks, and the shape stays (one iteration)."""
    a = ccrobot.solve(single, tensions(C1=9.5))
    b = ccrobot.solve(single, tensions(C1=9.25), previous=a)
    assert b.converged and b.iterations == 1
    np.testing.assert_array_equal(b.span_tensions[0, :2], 9.25)  # [N]
    np.testing.assert_array_equal(b.span_tensions[0, 2:], a.span_tensions[0, 2:])
    np.testing.assert_allclose(b.state, a.state, atol=1e-12)


@pytest.mark.parametrize(("preset", "moved_um"), [("single", 44.3), ("dual", 93.7)])
def test_small_reversal_sticks_only_near_the_top(preset, moved_um, request):
    """docs/model.md section 2: a 0.25 N reversal on C1 sticks from 7.4 N up (7.35 N still
    slips one span); 5.7 -> 5.45 N changes 6 of the 13 spans by more than 1 uN (the two
    straight-entry spans follow the drive, the next four slip) and moves the tip by 44 um
    (`single`) / 94 um (`dual`)."""
    robot = request.getfixturevalue(preset)

    def reversal(T):
        a = ccrobot.solve(robot, tensions(C1=T))
        b = ccrobot.solve(robot, tensions(C1=T - 0.25), previous=a)
        assert b.converged
        changed = np.abs(b.span_tensions[0, :13] - a.span_tensions[0, :13]) > 1e-6  # [N]
        return changed, np.linalg.norm(b.tip_position - a.tip_position)

    changed, moved = reversal(5.7)
    assert changed.sum() == 6 and changed[:6].all()
    assert moved * 1e6 == pytest.approx(moved_um, abs=0.05)  # [um]
    changed, moved = reversal(7.4)
    assert changed.sum() == 2 and moved < 1e-12  # [m]
    assert reversal(7.35)[0].sum() == 3


@pytest.mark.parametrize("preset", ["single", "dual"])
def test_plane_c_stroke(preset, request):
    """Plane C, C1 = C3 = 4 N, C2 = 2 N, loaded and released with memory: every step
    converges and the release ends straight."""
    robot = request.getfixturevalue(preset)
    levels, path = _stroke(robot, tensions(C1=4.0, C3=4.0, C2=2.0), n=11)
    assert all(r.converged for r in path)
    assert np.abs(path[-1].tip_position[:2]).max() < 1e-12  # [m]


def test_every_span_lies_in_its_friction_cone(dual):
    """After a partial release, each span of the solved state lies in the cone of its
    proximal neighbour, T e^{-mu dphi} .. T e^{+mu dphi}, at the solved geometry."""
    model = model_arrays(dual)
    a = ccrobot.solve(dual, tensions(C1=3.0, C2=2.0))
    b = ccrobot.solve(dual, tensions(C1=2.0, C2=1.8), previous=a)
    assert b.converged
    for c in (0, 1):
        n = model.n_nodes[c] - 1
        S, _ = deflection_sums(b.cable_points[c, :n + 1])
        T = np.r_[[2.0, 1.8][c], b.span_tensions[c, :n]]
        dphi = np.diff(np.r_[0.0, S[:n]])
        ratio = T[1:] / T[:-1]
        assert np.all(ratio >= np.exp(-dual.cables.mu * dphi) * (1 - 1e-9))
        assert np.all(ratio <= np.exp(dual.cables.mu * dphi) * (1 + 1e-9))


def test_memory_fast_equals_loop(dual):
    a = ccrobot.solve(dual, tensions(C1=3.0, C2=2.0))
    kw = dict(previous=a, tol=1e-12)
    fast = ccrobot.solve(dual, tensions(C1=2.2, C2=1.9), **kw)
    loop = ccrobot.solve(dual, tensions(C1=2.2, C2=1.9), method="loop", **kw)
    assert fast.converged and loop.converged
    np.testing.assert_allclose(fast.state, loop.state, atol=1e-9)  # [m, rad]


def test_friction_runaway_is_its_own_status(single):
    """A jump that the iteration cannot follow from the previous state (budget of 3 map
    evaluations) is FRICTION_RUNAWAY, not a converged answer; no continuation is tried."""
    a = ccrobot.solve(single, tensions(C1=1.0))
    res = ccrobot.solve(single, tensions(C1=7.0), previous=a, max_iter=3)
    assert res.status == Status.FRICTION_RUNAWAY and res.load_fraction == 1.0
    with pytest.raises(RuntimeError, match="friction_runaway"):
        res.raise_for_status()


def test_previous_without_span_tensions_is_refused(single):
    light = ccrobot.solve(single, tensions(C1=1.0), full_output=False)
    with pytest.raises(ValueError, match="full_output=False"):
        ccrobot.solve(single, tensions(C1=1.0), previous=light)
