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
    """99.7-99.75 % converge; 65.8-65.9 % of those exceed 8 % (median 10.3 %, max 14.9 %).
    One set (1582) is on the edge of convergence: the fast-math rounding of the compiled map,
    which depends on numba's compile history, decides it (docs/model.md section 5); every
    other set is the same in both binaries."""
    _, res = batch
    ok = res.converged
    assert 100 * ok.mean() in (pytest.approx(99.70, abs=1e-9), pytest.approx(99.75, abs=1e-9))
    peak = res.peak_strain.max(axis=-1)[ok]
    exceed = 100 * (peak > 0.08).mean()  # [%]: 1313 of 1994, or 1314 of 1995 with set 1582
    assert exceed in (pytest.approx(100 * 1313 / 1994), pytest.approx(100 * 1314 / 1995))
    assert 100 * np.median(peak) == pytest.approx(10.3, abs=0.05)  # [%]
    assert 100 * peak.max() == pytest.approx(14.9, abs=0.05)  # [%]


def test_every_failure_has_its_status_and_reason(batch):
    """The 5 or 6 that do not converge (the edge set 1582 above) are
    no_equilibrium_on_load_path, continuation stopped at 95.7-99.8 % of the load; their reason
    names it."""
    _, res = batch
    bad = ~res.converged
    assert list(np.nonzero(bad)[0]) in ([847, 1210, 1296, 1332, 1547], [847, 1210, 1296, 1332, 1547, 1582])
    assert np.all(res.status[bad] == Status.NO_EQUILIBRIUM_ON_LOAD_PATH)
    frac = res.load_fraction[bad]
    assert frac.min() == pytest.approx(0.957, abs=5e-4) and frac.max() == pytest.approx(
        0.998, abs=5e-4
    )
    assert np.all(res.load_fraction[~bad] == 1.0)
    assert "load" in STATUS_REASONS[Status.NO_EQUILIBRIUM_ON_LOAD_PATH]


def test_strain_safe_scale_of_the_batch(dual, batch):
    """65.3 % reach the limit below scale 1 (median scale 0.84, smallest 0.41), 34.1 % are
    within it, 14 or 15 sets (the edge set of the batch) meet a solve that does not converge
    (solve_failed)."""
    t, _ = batch
    out = strain_safe_scale(ccrobot.Solver(dual), t)
    n = t.shape[0]
    assert n == 2000
    # 1305 (65.3 %) reach the limit, or 1304 when the edge set's solve fails; 681 (34.1 %) within
    assert (out.status == ScaleStatus.LIMIT_REACHED).sum() in (1305, 1304)
    assert (out.status == ScaleStatus.WITHIN_LIMIT).sum() == 681
    failed = out.status == ScaleStatus.SOLVE_FAILED
    assert failed.sum() in (14, 15) and np.all(out.solve_status[failed] != Status.CONVERGED)
    assert np.median(out.scale) == pytest.approx(0.84, abs=0.005)
    assert out.scale.min() == pytest.approx(0.41, abs=0.005)
