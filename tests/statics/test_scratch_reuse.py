"""The batch kernel reuses its scratch arrays from one load case to the next
(``statics._entry.solve_range``): a case's result must not depend on the cases solved before
it in the same call. Superelastic ``dual`` beyond the onset, where the material law's Newton
iteration is warm-started from the last map's curvature (kept in the scratch): a warm start
carried over from the previous case would change the last bits."""

from __future__ import annotations

import numpy as np

import ccrobot
from ccrobot.bench.speed import workspace_tensions


def test_every_case_of_a_serial_batch_equals_its_own_solve(dual):
    solver = ccrobot.Solver(dual)
    t = workspace_tensions(24, 5, limits=(9.5, 5.0))  # large deflection: past the onset
    batch = solver.solve(t, parallel=False)
    backwards = solver.solve(t[::-1], parallel=False)
    assert batch.converged.all()
    assert batch.peak_strain.max() > 0.02  # [-] beyond the onset strain (1 %)
    for k in range(t.shape[0]):
        one = solver.solve(t[k])
        np.testing.assert_array_equal(batch.state[k], one.state)  # bit for bit
        np.testing.assert_array_equal(backwards.state[-1 - k], one.state)
        assert batch.iterations[k] == one.iterations == backwards.iterations[-1 - k]
