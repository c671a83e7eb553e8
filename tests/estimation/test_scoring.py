"""Metrics against the truth: hand-made estimates with known errors."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.estimation.scoring import METRIC_KEYS, score_estimates, truth_at
from ccrobot.frames import Recording, Stream


def _rec():
    # truth knots: no contact, a press at s = 10 mm (0 -> 0.2 N -> 0), no contact
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    F = np.zeros((5, 3))
    F[2, 0] = 0.2
    on = np.array([False, False, True, False, False])
    s = np.where(on, 0.01, np.nan)
    return Recording(
        "twin_session",
        {
            "truth": Stream(
                t,
                {
                    "contact_force": F,
                    "contact_s": s,
                    "contact_theta": np.where(on, 0.5, np.nan),
                    "in_contact": on,
                },
            )
        },
    )


def test_truth_interpolates_inside_a_press():
    tr = truth_at(_rec(), np.array([0.5, 1.5, 2.0, 2.5, 3.5]))
    assert np.allclose(tr["force"][:, 0], [0, 0.1, 0.2, 0.1, 0])  # N
    assert list(tr["in_contact"]) == [False, True, True, True, False]
    assert np.allclose(tr["s"][1:4], 0.01) and np.isnan(tr["s"][0])


def test_metrics_of_known_errors():
    rec = _rec()
    t = np.array([0.5, 1.5, 2.0, 2.5, 3.5])
    est = {
        "time": t,
        "valid": np.ones(5, bool),
        "contact": np.array([True, True, True, True, False]),
        "observable": np.array([False, True, True, False, False]),
        "force": np.array([[0, 0, 0], [0.11, 0, 0], [0.2, 0, 0], [0.1, 0.003, 0], [0, 0, 0]]),
        "s": np.array([0.02, 0.011, 0.0095, 0.014, np.nan]),
        "s_low": np.array([np.nan, 0.0095, 0.009, 0.0, np.nan]),
        "s_high": np.array([np.nan, 0.0115, 0.0098, 0.02, np.nan]),
    }
    m = score_estimates(rec, est, rate_hz=100.0)
    assert set(m) == set(METRIC_KEYS)
    assert m["force_error_mean_mN"] == pytest.approx((10 + 0 + 3) / 3)
    assert m["force_error_max_mN"] == pytest.approx(10)
    assert m["location_error_mean_mm"] == pytest.approx(0.75)  # observable: 1.0, 0.5 mm
    assert m["location_error_max_mm_all"] == pytest.approx(4.0)
    assert m["observable_fraction"] == pytest.approx(2 / 3)
    assert m["coverage_95"] == pytest.approx(2 / 3)  # 1.5 s in, 2.0 s out (9.8 < 10 mm), 2.5 s in
    assert m["false_contact_rate"] == pytest.approx(0.5)  # 0.5 s: contact said, none true
    assert m["n_frames"] == 5 and m["rate_hz"] == 100.0


def test_session_without_contact_truth():
    rec = Recording("twin_session", {"truth": Stream([0.0, 1.0], {"travel": np.zeros(2)})})
    with pytest.raises(ValueError, match="contact truth"):
        truth_at(rec, np.array([0.5]))


def test_magnitude_missed_contacts_and_force_coverage():
    """A missed contact (called no contact, zero force) counts in the force errors and the
    missed rate; the force ellipsoid holds the truth where the error is small against the
    covariance (a full covariance, and the diagonal of force_std without one)."""
    rec = _rec()
    t = np.array([0.5, 1.5, 2.0, 2.5, 3.5])  # true |F|: 0, 0.1, 0.2, 0.1, 0 N
    sd = 0.01  # N
    est = {
        "time": t,
        "valid": np.ones(5, bool),
        "contact": np.array([False, True, True, False, False]),
        "observable": np.array([False, True, True, False, False]),
        # 1.5 s: 0.13 N along x (3 sd: outside the 95 % ellipsoid, 2.8 sd); 2.0 s: 0.2 N
        # with 0.01 N across (1 sd: inside); 2.5 s: missed (zero force)
        "force": np.array([[0, 0, 0], [0.13, 0, 0], [0.2, 0.01, 0], [0, 0, 0], [0, 0, 0]]),
        "force_std": np.full((5, 3), sd),
        "s": np.array([np.nan, 0.011, 0.0095, np.nan, np.nan]),
        "s_low": np.array([np.nan, 0.0095, 0.009, np.nan, np.nan]),
        "s_high": np.array([np.nan, 0.0115, 0.0098, np.nan, np.nan]),
    }
    m = score_estimates(rec, est)
    assert m["missed_contact_rate"] == pytest.approx(1 / 3)  # 2.5 s of 1.5, 2.0, 2.5 s
    assert m["false_contact_rate"] == pytest.approx(0.0)
    assert m["force_error_mean_mN"] == pytest.approx((30 + 10 + 100) / 3)
    mag = (30 + (np.hypot(0.2, 0.01) - 0.2) * 1e3 + 100) / 3
    assert m["force_magnitude_error_mean_mN"] == pytest.approx(mag)
    assert m["force_coverage_95"] == pytest.approx(0.5)  # of the two frames called contact
    # a full covariance wide along x holds the 1.5 s frame too; one narrow across y drops 2.0 s
    cov = np.broadcast_to(np.diag([0.03**2, sd**2, sd**2]), (5, 3, 3)).copy()
    assert score_estimates(rec, {**est, "force_cov": cov})["force_coverage_95"] == 1.0
    cov[:] = np.diag([0.03**2, 0.001**2, sd**2])
    assert score_estimates(rec, {**est, "force_cov": cov})["force_coverage_95"] == 0.5
