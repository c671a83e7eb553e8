"""The rod's rims-on load continuation over a dense load scan: every case converges with the
core model's closed-notch set (a failed or non-finite load step is cut back and retried from
the last converged level, see :func:`ccrobot.baselines._rod_batch._solve_path`)."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import solve_rod

# solver tolerance of the rims' gap [m] (as in test_rod_rims.py)
GAP_TOL = 1e-12


def _check_against_core(robot, T):
    rod = solve_rod(robot, T)
    core = ccrobot.solve(robot, T)
    assert np.all(core.converged), T[~core.converged]
    bad = ~rod.converged
    assert not np.any(bad), (T[bad], np.asarray(rod.status)[bad], rod.load_fraction[bad])
    # the closed sets agree, except a notch at its closure load: closed in one model with a
    # rim force < 2 % of the case's largest, open in the other by < 5 um (the rod's rim
    # forces are a few % above the core's: different root and shear models; at 15.5 and
    # 17 N the rod closes the next notch with ~0.03 N where the core leaves it 1.6 / 2.3 um)
    for k in np.argwhere(np.any(rod.closed_notches != core.closed_notches, axis=-1)).ravel():
        for i in np.nonzero(rod.closed_notches[k] != core.closed_notches[k])[0]:
            shut, other = (rod, core) if rod.closed_notches[k, i] else (core, rod)
            assert shut.rim_force[k, i] < 0.02 * shut.rim_force[k].max(), (T[k], i)
            assert 0.0 <= other.ring_gap[k, i] < 5e-6, (T[k], i)  # [m]
    assert np.all(np.isfinite(rod.min_ring_gap))
    assert np.all(rod.min_ring_gap >= -GAP_TOL)  # [m]
    return rod


@pytest.mark.slow  # ~100 s CPU (2-core shared machine): 37 rod cases, most through load continuation
def test_single_scan_every_half_newton_converges(single):
    # C1 12-30 N every 0.5 N (notches closing one after another along the load path; 19 N
    # ended at status 6 when the continuation had 24 attempts in all): one batch
    c1 = np.arange(12.0, 30.0 + 1e-9, 0.5)
    T = np.zeros((c1.size, 8))
    T[:, 0] = c1
    rod = _check_against_core(single, T)
    # the closures grow with the load (at least 4 closed from 16 N on)
    n_closed = np.count_nonzero(rod.closed_notches, axis=-1)
    assert np.all(np.diff(n_closed) >= 0), n_closed
    assert np.all(n_closed[c1 >= 16.0] >= 4), n_closed


def test_dual_combinations_converge(dual):
    # segment A's top cable with segment B's: closures in both segments
    combos = [(9.5, 4.3), (12.0, 2.0), (14.0, 6.0), (18.0, 4.3)]
    T = np.zeros((len(combos), 8))
    T[:, 0] = [c[0] for c in combos]
    T[:, 1] = [c[1] for c in combos]
    _check_against_core(dual, T)


def test_dual_working_range_set_with_a_closed_web_under_compression(dual):
    # set 1296 of the working-range batch (tests/statics/test_working_range.py), whose core
    # load path ended at 99.8 % of the load while the rim solve of the closed first web of
    # segment B failed: the rod converges with the core's six closed notches of segment B,
    # tips 0.10 mm apart (different root and shear models)
    t = np.random.default_rng(17).uniform(0.0, 9.5, (2000, 8))[1296:1297]
    rod = _check_against_core(dual, t)
    assert list(np.nonzero(rod.closed_notches[0])[0]) == [12, 14, 16, 18, 20, 22]
    core = ccrobot.solve(dual, t)
    gap = np.linalg.norm(rod.tip_position - core.tip_position, axis=-1)
    assert gap[0] == pytest.approx(0.10e-3, abs=0.01e-3)  # [m]
    assert 100 * rod.peak_strain.max() == pytest.approx(12.7, abs=0.05)  # [%]
    assert 100 * core.peak_strain.max() == pytest.approx(12.8, abs=0.05)  # [%]
