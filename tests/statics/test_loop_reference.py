"""The compiled fast path against the per-beam loop reference; warm starts.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from statics.cases import (
    tensions,
)

# 10. Fast path == per-beam loop reference
# --------------------------------------------------------------------------------------

LOOP_CASES = {
    "single-linear tbcm": ("single_linear", dict(tensions=tensions(C1=5.0, C2=1.0))),
    "single tbcm_e unloading": (
        "single",
        dict(tensions=tensions(C1=6.0, C4=2.0), unloading=True, beam="tbcm_e"),
    ),
    "dual bcm contact": (
        "dual",
        dict(
            tensions=tensions(C1=2.0, C2=3.0),
            beam="bcm",
            contact=ccrobot.Contact([0.1, 0.2, 0.0], s=0.03),
        ),
    ),
    "dual-linear eb tip force": (
        "dual_linear",
        dict(tensions=tensions(C3=4.0, C6=3.0), beam="eb", tip_force=[0.0, 0.1, -0.05]),
    ),
}


@pytest.mark.parametrize("case", list(LOOP_CASES))
def test_fast_path_equals_the_loop_reference(case, request):
    preset, kw = LOOP_CASES[case]
    robot = request.getfixturevalue(preset)
    fast = ccrobot.solve(robot, tol=1e-12, **kw)
    loop = ccrobot.solve(robot, tol=1e-12, method="loop", **kw)
    assert fast.converged and loop.converged
    assert loop.info["method"] == "loop"
    np.testing.assert_allclose(fast.state[:, [0, 1]], loop.state[:, [0, 1]], atol=1e-9)  # [m]
    np.testing.assert_allclose(fast.state[:, 2], loop.state[:, 2], atol=1e-9)  # [rad]
    np.testing.assert_allclose(fast.tip_pose[:3, 3], loop.tip_pose[:3, 3], atol=1e-9)  # [m]
    np.testing.assert_allclose(fast.tip_pose[:3, :3], loop.tip_pose[:3, :3], atol=1e-9)
    assert np.abs(fast.state[:, 2]).max() > 5e-3  # [rad] a real deflection


# --------------------------------------------------------------------------------------
# 11. Warm start
# --------------------------------------------------------------------------------------


def test_warm_start_from_the_solution_converges_in_one_iteration(dual):
    t = tensions(C1=4.0, C2=2.0)
    cold = ccrobot.solve(dual, t)
    for x0 in (cold, cold.state):
        warm = ccrobot.solve(dual, t, x0=x0)
        assert warm.converged and warm.iterations == 1
        np.testing.assert_array_equal(warm.state, cold.state)


def test_warm_start_from_a_neighbouring_load_saves_iterations(dual):
    """A load 0.1 % away (a control loop's next sample): 6 iterations instead of 8 at
    tol 1e-12 (4 instead of 5 at the default 1e-8, where two solves of one fixed point may
    differ by 1e-8). (The iteration converges linearly, so the saving shrinks with the
    distance: measured, a 2.5 % step saves nothing on ``dual``.)"""
    near = tensions(C1=4.0, C2=2.0)
    cold_near = ccrobot.solve(dual, near, tol=1e-12)
    cold = ccrobot.solve(dual, near * 1.001, tol=1e-12)
    warm = ccrobot.solve(dual, near * 1.001, x0=cold_near, tol=1e-12)
    assert warm.converged and cold.converged
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.state, cold.state, atol=1e-9)  # [m, rad]


# --------------------------------------------------------------------------------------
