"""What the default tolerance costs in accuracy (``ccrobot.statics.solver.DEFAULT_TOL`` = 1e-8,
docs/speed.md): on every preset, over 2,000 seeded working-range and large-deflection
cases each (``ccrobot.bench.speed.workspace_tensions``, seed 2), the tip lies within 0.0017 um
and 7.5e-8 rad, the base force within 2.7e-8 N, of the answer at tol 1e-14. (Before issue 10
the docs said 0.0012 um, 5e-8 rad and 1.5e-8 N, which these sets exceed: measured maxima
1.68e-9 m, 7.2e-8 rad, 2.6e-8 N.)"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ccrobot
from ccrobot.bench.speed import workspace_tensions
from ccrobot.statics.solver import DEFAULT_TOL


@pytest.mark.parametrize("name", ["dual", "dual-linear", "single", "single-linear"])
@pytest.mark.parametrize("limits", [(6.0, 3.0), (9.5, 5.0)], ids=["working", "large"])
def test_default_tolerance_is_four_decades_below_the_tracker(name, limits):
    assert DEFAULT_TOL == 1e-8
    robot = ccrobot.load_robot(name)
    cases = workspace_tensions(2000, 2, limits=limits)
    res = ccrobot.solve(robot, cases, parallel=True)
    ref = ccrobot.solve(robot, cases, parallel=True, tol=1e-14, max_iter=500)
    assert np.all(res.converged) and np.all(ref.converged)
    tip = np.linalg.norm(res.tip_position - ref.tip_position, axis=-1)
    rel = np.einsum("nji,njk->nik", res.tip_pose[:, :3, :3], ref.tip_pose[:, :3, :3])
    angle = Rotation.from_matrix(rel).magnitude()
    force = np.linalg.norm(res.base_wrench[:, :3] - ref.base_wrench[:, :3], axis=-1)
    assert tip.max() <= 1.7e-9  # [m] 0.0017 um
    assert angle.max() <= 7.5e-8  # [rad]
    assert force.max() <= 2.7e-8  # [N]
    assert tip.max() > 1e-11  # the tolerance is not met by luck at 1e-14 already
