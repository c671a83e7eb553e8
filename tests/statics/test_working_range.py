"""The working range beyond one cable (docs/model.md section 5): a random 0-9.5 N batch on all
eight cables of `dual`. Every case converges."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import ScaleStatus, Status, strain_safe_scale


@pytest.fixture(scope="module")
def batch(dual):
    t = np.random.default_rng(17).uniform(0.0, 9.5, (2000, 8))
    return t, ccrobot.solve(dual, t)


def test_random_batch_converges_to_the_documented_share(batch):
    """Every set converges; 66.0 % exceed 8 % (median 10.3 %, max 15.2 %). The kernel's
    floating-point results do not depend on what numba compiled before it (no fast-math
    reassociation, docs/speed.md), so the count is one number
    (tests/statics/test_deterministic_kernel.py)."""
    _, res = batch
    ok = res.converged
    assert ok.sum() == 2000
    assert np.all(res.load_fraction == 1.0)
    peak = res.peak_strain.max(axis=-1)[ok]
    assert (peak > 0.08).sum() == 1319  # 66.0 % of 2000
    assert 100 * np.median(peak) == pytest.approx(10.3, abs=0.05)  # [%]
    assert 100 * peak.max() == pytest.approx(15.2, abs=0.05)  # [%]


# the sets whose load path ended at 95.7-99.8 % of the load (no_equilibrium_on_load_path)
# while the rim-force solve of a closed notch whose open web buckles failed on an iterate
# that landed where the web has no response (docs/model.md section 4, the rims)
AT_THE_WEB_EDGE = [847, 1210, 1296, 1332, 1547]


def test_closed_webs_at_their_buckling_edge_converge(dual, batch):
    """Those sets converge with the first segment-B notch (beam 12, whose open web would buckle
    under its 25-31 N) closed by 0.8-2.8 N of rim force, at 12.8-15.2 % peak strain, the
    kernel and the loop reference at the same equilibrium (both to tol 1e-8 of the state)."""
    t, res = batch
    assert np.all(res.converged[AT_THE_WEB_EDGE])
    assert np.all(res.closed_notches[AT_THE_WEB_EDGE, 12])
    fz = res.beam_loads[AT_THE_WEB_EDGE, 12, 1]
    assert np.all((fz > -31.0) & (fz < -24.5))  # [N] compression
    rim = res.rim_force[AT_THE_WEB_EDGE, 12]
    assert np.all((rim > 0.8) & (rim < 2.8))  # [N]
    peak = 100 * res.peak_strain[AT_THE_WEB_EDGE].max(axis=-1)
    assert peak.min() == pytest.approx(12.8, abs=0.05)  # [%]
    assert peak.max() == pytest.approx(15.2, abs=0.05)  # [%]
    two = AT_THE_WEB_EDGE[2:4]
    loop = ccrobot.solve(dual, t[two], method="loop")
    assert np.all(loop.converged)
    np.testing.assert_allclose(loop.state, res.state[two], rtol=0, atol=5e-8)  # [rad, m]
    np.testing.assert_allclose(loop.tip_position, res.tip_position[two], rtol=0, atol=1e-9)


def test_strain_safe_scale_of_the_batch(dual, batch):
    """65.3 % reach the limit below scale 1 (median scale 0.84, smallest 0.41), 34.1 % are
    within it, 13 sets meet a solve that does not converge (solve_failed: at a scaled load
    below the limit, the load path ends with attempts that run out of iterations)."""
    t, _ = batch
    out = strain_safe_scale(ccrobot.Solver(dual), t)
    n = t.shape[0]
    assert n == 2000
    # 1306 (65.3 %) reach the limit, 681 (34.1 %) within
    assert (out.status == ScaleStatus.LIMIT_REACHED).sum() == 1306
    assert (out.status == ScaleStatus.WITHIN_LIMIT).sum() == 681
    failed = out.status == ScaleStatus.SOLVE_FAILED
    assert failed.sum() == 13 and np.all(out.solve_status[failed] != Status.CONVERGED)
    assert np.median(out.scale) == pytest.approx(0.84, abs=0.005)
    assert out.scale.min() == pytest.approx(0.41, abs=0.005)
    # where they fail: inside the limit (3.6-7.5 % at the scale verified), the load path of
    # the scaled set stops 2^-14 short of it (12 sets) or at 0.99963 (a step to the full load
    # past the beam angle limit)
    assert 100 * out.peak_strain[failed].max() == pytest.approx(7.5, abs=0.05)
    assert 100 * out.peak_strain[failed].min() == pytest.approx(3.6, abs=0.05)
    at = ccrobot.solve(dual, out.upper[failed, None] * t[failed])
    assert np.all(at.status == Status.NO_EQUILIBRIUM_ON_LOAD_PATH)
    assert (at.load_fraction == 1.0 - 2.0**-14).sum() == 12
    assert at.load_fraction.min() == pytest.approx(0.99963, abs=5e-6)
    # with 500 iterations per attempt 11 of them converge: a slow iteration, not shown to be
    # an absence of equilibrium; 2 sets remain
    more = ccrobot.solve(dual, out.upper[failed, None] * t[failed], max_iter=500)
    assert more.converged.sum() == 11
    out500 = strain_safe_scale(ccrobot.Solver(dual, max_iter=500), t)
    assert list(np.nonzero(out500.status == ScaleStatus.SOLVE_FAILED)[0]) == [1255, 1370]
