"""The rod's rims-on load continuation over a dense load scan: every case converges with the
core model's closed-notch set (a failed or non-finite load step is cut back and retried from
the last converged level, see :func:`ccrobot.baselines._rod_batch._solve_path`), the scan's
cases where notches close one after another (taken from the same batch: a case of a batch is
the same solve as on its own, bit for bit, tests/baselines/test_rod_rims.py), and the level
of the load path from which the rims take over."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import solve_rod

# solver tolerance of the rims' gap [m] (as in test_rod_rims.py)
GAP_TOL = 1e-12
# C1 12-30 N every 0.5 N on `single` (notches closing one after another along the load path;
# 19 N ended at status 6 when the continuation had 24 attempts in all)
SCAN_C1 = np.arange(12.0, 30.0 + 1e-9, 0.5)


def _check_against_core(robot, T, solved=None):
    rod, core = solved if solved is not None else (solve_rod(robot, T), ccrobot.solve(robot, T))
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


# the rod's cold start (tests/baselines/test_rod_compile_once.py): it compiles the rod in a
# fresh process and shares it with the run's cache, ~25-30 s of CPU
_ROD_COLD = "test_rod_compile_once.py::test_a_closing_case_compiles_each_rod_kernel_once"
# how long this file's worker waits for it at most [s of wall time]
_ROD_COLD_WAIT_S = 300.0


@pytest.fixture(scope="module", autouse=True)
def _rod_shared_by_its_cold_start(request):
    """On an xdist worker of a run that also holds the rod's cold start (on the other worker:
    tests/conftest.py queues this file as a group of its own, next after the statics cold
    start), wait until the cold start has shared the rod's entry point with the run's cache
    rather than compile the rod a second time here: the queue alone leaves a few seconds
    between the two on a fresh clone, and this worker reaches this file first when the statics
    cold start is the quicker. The wait is idle (a poll of the index file every 0.5 s) and
    bounded; on its bound the rod is compiled here, as without it."""
    if not hasattr(request.config, "workerinput"):
        return  # one process: the cold start runs first (tests/conftest.py)
    if not any(item.nodeid.endswith(_ROD_COLD) for item in request.session.items):
        return
    from ccrobot.baselines._rod_batch import solve_batch

    # numba's cache of the entry point: its index file (none without a cache)
    cache_file = getattr(getattr(solve_batch, "_cache", None), "_cache_file", None)
    index = Path(cache_file._index_path) if cache_file is not None else None
    deadline = time.monotonic() + _ROD_COLD_WAIT_S
    while index is not None and not index.exists() and time.monotonic() < deadline:
        time.sleep(0.5)


def _scan_tensions():
    T = np.zeros((SCAN_C1.size, 8))
    T[:, 0] = SCAN_C1
    return T


@pytest.fixture(scope="module")
def single_scan(single):
    """(rod, core) on the scan, one batch each, solved once for the tests of this file."""
    T = _scan_tensions()
    return solve_rod(single, T), ccrobot.solve(single, T)


def _case(c1):
    """Index of C1 = ``c1`` [N] in the scan."""
    (k,) = np.flatnonzero(SCAN_C1 == c1)
    return int(k)


@pytest.mark.slow  # ~90 s CPU (shared 2-core machine, load ~10): 37 rod cases, most through continuation
def test_single_scan_every_half_newton_converges(single, single_scan):
    # one batch (the module's)
    rod = _check_against_core(single, _scan_tensions(), solved=single_scan)
    # the closures grow with the load (at least 4 closed from 16 N on)
    n_closed = np.count_nonzero(rod.closed_notches, axis=-1)
    assert np.all(np.diff(n_closed) >= 0), n_closed
    assert np.all(n_closed[SCAN_C1 >= 16.0] >= 4), n_closed


def test_failed_rims_on_steps_are_cut_back_early(single_scan):
    # a rims-on load step is cut back after ROD_RIMS_STEP_MAX_PASSES shooting passes
    # (docs/baselines.md): the scan took 0.70 M passes, 0.81 M when such a step ran on to its
    # standstill or its 60 outer iterations; the bound leaves room for the shared kernels'
    # rounding, which moves the load path by a few %
    rod, _core = single_scan
    assert int(np.sum(rod.info["shooting_passes"])) < 760_000, rod.info["shooting_passes"]


def test_many_closures_agree_with_the_core(single_scan):
    # 20 N on C1 (beyond the presets' range, a geometry check): both models close every
    # in-plane notch of the segment and no other, each at about the closure angle
    k = _case(20.0)
    rod, core = single_scan
    assert rod.converged[k] and core.converged[k]
    assert list(np.nonzero(rod.closed_notches[k])[0]) == [0, 2, 4, 6, 8, 10]
    assert np.array_equal(rod.closed_notches[k], core.closed_notches[k])
    assert rod.min_ring_gap[k] >= -GAP_TOL
    # closure angles [deg]: rod and core within 0.3 deg (different root and shear models)
    th_rod = np.degrees(rod.state[k][rod.closed_notches[k], 2])
    th_core = np.degrees(core.state[k][core.closed_notches[k], 2])
    assert np.allclose(th_rod, th_core, atol=0.3), (th_rod, th_core)
    # the rim forces fall from base to tip as the cut moment does, in both models
    assert np.all(np.diff(rod.rim_force[k][rod.closed_notches[k]]) < 0)
    assert np.all(np.diff(core.rim_force[k][core.closed_notches[k]]) < 0)


@pytest.mark.parametrize("c1", [16.0, 19.0, 22.0, 24.0])
def test_closing_one_after_another_converges(single_scan, c1):
    # notches closing one after another along the load path: the rod converges with the
    # core's closed set (these cases ended with no equilibrium on the load path, status 6,
    # when the rims-on continuation restarted from straight, or when a failed rims-free pass
    # with NaN gaps was taken for one whose notches all stay open)
    k = _case(c1)
    rod, core = single_scan
    assert rod.converged[k] and core.converged[k], rod.status_names[k]
    assert np.array_equal(rod.closed_notches[k], core.closed_notches[k])
    assert np.count_nonzero(rod.closed_notches[k]) >= 4
    assert rod.min_ring_gap[k] >= -GAP_TOL  # [m]


@pytest.fixture(scope="module")
def closing_16(single):
    """`single` at C1 = 16 N on its own: four notches close along the load path."""
    return solve_rod(single, {"C1": 16.0})


def test_the_rims_take_over_at_the_last_open_level(single, closing_16):
    # the rims-free load path stops at its first converged level with a notch through its
    # neighbour; the rims take over from the level before it, the last one with every notch
    # open (the rims' equilibrium too, up to that load), not from straight: there the
    # rims-free equilibrium has every notch open, and the rims-on path from there converges
    lam = float(closing_16.info["rims_from"])
    assert closing_16.converged and np.count_nonzero(closing_16.closed_notches) >= 4
    assert 0.0 < lam < 1.0, lam
    below = solve_rod(single, {"C1": lam * 16.0})
    assert below.converged and not below.closed_notches.any()
    assert below.min_ring_gap >= 0.0  # [m]
    assert np.isnan(below.info["rims_from"])  # the rims never came on


def test_a_non_finite_rims_free_pass_is_not_an_open_result(single, closing_16):
    # warm-started at 16 N's equilibrium, one step to 17 N without load continuation: the
    # rims-free pass goes non-finite (traced), and its NaN gaps are not notches known to be
    # open: the rims take over from the start shape and converge (taken as open, the case
    # ended non_finite)
    rod = solve_rod(single, {"C1": 17.0}, x0=closing_16, continuation=False)
    assert rod.converged, rod.status_names
    assert rod.info["rims_from"] == 0.0  # the rims on from the start shape
    assert np.count_nonzero(rod.closed_notches) >= 5
    assert rod.min_ring_gap >= -GAP_TOL  # [m]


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
