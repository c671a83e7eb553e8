"""The fast model against the project's Cosserat rod with the same superelastic law, at the
top of segment A's documented range (C1 = 9.5 N, loading): the check of the mean bending
moment at which the beams take their secant stiffness (docs/model.md section 5). With the
compression's arm left out (the mean moment M + F_r h / 2) the tips were 1.30 mm (`single`)
and 3.14 mm (`dual`) apart; with the end moments' average 0.40 / 0.99 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import solve_rod


@pytest.mark.parametrize(
    ("preset", "bound_mm", "measured_mm"),
    [("single", 0.5, 0.08), ("dual", 1.0, 0.22)],
)
def test_tip_within_the_rod_at_the_top_of_the_range(preset, bound_mm, measured_mm):
    """Tip distance fast vs rod: 0.08 mm on `single`, 0.22 mm on `dual` (the documented
    figures, +-0.005 mm), within the bounds 0.5 / 1.0 mm."""
    robot = ccrobot.load_robot(preset)
    fast = ccrobot.solve(robot, {"C1": 9.5})
    rod = solve_rod(robot, {"C1": 9.5})
    assert fast.converged and rod.converged
    gap_mm = np.linalg.norm(fast.tip_position - rod.tip_position) * 1e3
    assert gap_mm < bound_mm
    assert gap_mm == pytest.approx(measured_mm, abs=0.005)  # [mm]
