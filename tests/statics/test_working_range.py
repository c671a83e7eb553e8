"""The working range beyond one cable (docs/model.md section 5): a random 0-9.5 N batch on all
eight cables of `dual`. Every case either converges or ends with a specific status and reason."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import STATUS_REASONS, ScaleStatus, Status, strain_safe_scale


@pytest.fixture(scope="module")
def batch(dual):
    t = np.random.default_rng(17).uniform(0.0, 9.5, (2000, 8))
    return t, ccrobot.solve(dual, t)


def test_random_batch_converges_to_the_documented_share(batch):
    """99.75 % converge; 65.9 % of those exceed 8 % (median 10.3 %, max 14.9 %). The kernel's
    floating-point results do not depend on what numba compiled before it (no fast-math
    reassociation, docs/speed.md), so the count is one number
    (tests/statics/test_deterministic_kernel.py)."""
    _, res = batch
    ok = res.converged
    assert ok.sum() == 1995
    peak = res.peak_strain.max(axis=-1)[ok]
    assert (peak > 0.08).sum() == 1314  # 65.9 % of 1995
    assert 100 * np.median(peak) == pytest.approx(10.3, abs=0.05)  # [%]
    assert 100 * peak.max() == pytest.approx(14.9, abs=0.05)  # [%]


def test_every_failure_has_its_status_and_reason(batch):
    """The 5 that do not converge are no_equilibrium_on_load_path, continuation stopped at
    95.7-99.8 % of the load; their reason names it."""
    _, res = batch
    bad = ~res.converged
    assert list(np.nonzero(bad)[0]) == [847, 1210, 1296, 1332, 1547]
    assert np.all(res.status[bad] == Status.NO_EQUILIBRIUM_ON_LOAD_PATH)
    frac = res.load_fraction[bad]
    assert frac.min() == pytest.approx(0.957, abs=5e-4) and frac.max() == pytest.approx(
        0.998, abs=5e-4
    )
    assert np.all(res.load_fraction[~bad] == 1.0)
    assert "load" in STATUS_REASONS[Status.NO_EQUILIBRIUM_ON_LOAD_PATH]


def test_strain_safe_scale_of_the_batch(dual, batch):
    """65.3 % reach the limit below scale 1 (median scale 0.84, smallest 0.41), 34.1 % are
    within it, 14 sets meet a solve that does not converge (solve_failed)."""
    t, _ = batch
    out = strain_safe_scale(ccrobot.Solver(dual), t)
    n = t.shape[0]
    assert n == 2000
    # 1305 (65.3 %) reach the limit, 681 (34.1 %) within
    assert (out.status == ScaleStatus.LIMIT_REACHED).sum() == 1305
    assert (out.status == ScaleStatus.WITHIN_LIMIT).sum() == 681
    failed = out.status == ScaleStatus.SOLVE_FAILED
    assert failed.sum() == 14 and np.all(out.solve_status[failed] != Status.CONVERGED)
    assert np.median(out.scale) == pytest.approx(0.84, abs=0.005)
    assert out.scale.min() == pytest.approx(0.41, abs=0.005)
