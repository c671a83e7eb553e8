"""Drift handling: the tare and the tracker recover injected zero offsets and drift."""

from dataclasses import replace

import numpy as np
import pytest

from ccrobot.sensing.drift import (
    ZeroTracker,
    ZeroTrackingParams,
    apply_calibration,
    known_state_blocks,
    offset_from_known_state,
    offsets_for_session,
)
from ccrobot.sensing.el3164 import COUNTS_FULL_SCALE, VOLTS_FULL_SCALE, voltage_from_counts
from ccrobot.sensing.features import features_from_volts
from ccrobot.sensing.fitting import score_sessions
from ccrobot.sensing.sessions import Session
from ccrobot.twin.calibration_rig import simulate_protocol


def _shifted(session, shift_V):
    counts = np.round(session.counts + np.asarray(shift_V) * COUNTS_FULL_SCALE / VOLTS_FULL_SCALE)
    return replace(session, session_id=session.session_id + "_shifted", counts=counts)


def test_known_state_solve_recovers_the_offset(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    rest = s.known_state & (s.time < cal.tare_duration)
    feats = features_from_volts(cal.features, voltage_from_counts(s.counts), s.time)[rest]
    base, resid = offset_from_known_state(cal, feats)
    assert resid < 1e-6  # N: Newton converged
    shift = np.linspace(-0.3, 0.3, 8)  # V, several N of apparent tension
    s2 = _shifted(s, shift)
    feats2 = features_from_volts(cal.features, voltage_from_counts(s2.counts), s2.time)[rest]
    got, _ = offset_from_known_state(cal, feats2)
    np.testing.assert_allclose(got - base, shift, atol=2e-3)  # V (quantisation + nonlinearity)


def test_tare_removes_an_injected_offset(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    shifted = _shifted(s, np.full(8, 0.25))  # about 0.4 N per cable
    none, _ = score_sessions(cal, [shifted], "none")
    tare, _ = score_sessions(cal, [shifted], "tare")
    clean, _ = score_sessions(cal, [s], "tare")
    assert none["overall"]["mean_abs_error_N"] > 0.25
    np.testing.assert_allclose(
        tare["overall"]["mean_abs_error_N"], clean["overall"]["mean_abs_error_N"], atol=0.01
    )


def test_tracking_follows_a_ramp_that_the_tare_misses(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    ramp = (s.time - s.time[0])[:, None] * np.full(8, 0.01)  # V/s: 0.3 V over the session
    drifting = replace(s, counts=np.round(s.counts + ramp * COUNTS_FULL_SCALE / VOLTS_FULL_SCALE))
    tare, _ = score_sessions(cal, [drifting], "tare")
    track, _ = score_sessions(cal, [drifting], "track")
    assert tare["overall"]["mean_abs_error_N"] > 0.15
    assert track["overall"]["mean_abs_error_N"] < 0.4 * tare["overall"]["mean_abs_error_N"]
    assert track["overall"]["mean_abs_error_N"] <= 0.10


def test_drift_recovery_on_stressed_sessions(unit, small_fit, small_protocol):
    """The issue's target: zero drift several times the paper's 0.12 N error, no refit."""
    cal = small_fit.calibration
    stressed = simulate_protocol(
        replace(unit, drift=unit.drift.scaled(4.0)),
        replace(small_protocol, n_sessions=2),
        seed=7,
        first_session=20,
    )
    result = {m: score_sessions(cal, stressed, m)[0]["overall"] for m in ("none", "tare", "track")}
    assert result["none"]["mean_abs_error_N"] > 3 * 0.12
    assert result["tare"]["mean_abs_error_N"] <= 0.15
    assert result["track"]["mean_abs_error_N"] <= 0.15
    assert result["track"]["mean_abs_error_N"] < result["tare"]["mean_abs_error_N"]


def test_zero_tracker_extrapolates_a_constant_rate():
    tr = ZeroTracker(ZeroTrackingParams(measurement_noise=1e-4), 2)
    with pytest.raises(ValueError, match="tare first"):
        tr.offset_at(0.0)
    for t in np.arange(0.0, 30.0, 1.0):
        tr.update(t, np.array([0.01 * t, -0.5]))
    np.testing.assert_allclose(tr.offset_at(35.0), [0.35, -0.5], atol=2e-3)
    with pytest.raises(ValueError, match="time order"):
        tr.update(1.0, np.zeros(2))
    with pytest.raises(ValueError, match="2 finite values"):
        tr.update(40.0, np.array([np.nan, 0.0]))


def test_tracking_is_causal(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    offset, meas = offsets_for_session(cal, s, "track")
    cut = s.n_samples // 2
    early = Session(s.session_id, s.time[:cut], s.counts[:cut], known_state=s.known_state[:cut])
    offset_early, _ = offsets_for_session(cal, early, "track")
    np.testing.assert_allclose(offset_early, offset[:cut], atol=1e-12)  # no look-ahead
    assert len(meas) > 5 and all(m.residual < 1e-6 for m in meas)


def test_without_known_state_column_the_first_seconds_are_the_tare(small_fit, small_sessions):
    cal = small_fit.calibration
    s = replace(small_sessions[4], known_state=None)
    res = apply_calibration(cal, s, "track")
    assert len(res.measurements) == 1
    assert np.all(res.estimate.offset == res.estimate.offset[0])


def test_blocks_and_bad_modes(small_fit, small_sessions):
    t = np.arange(100) / 100.0
    known = (t < 0.35) | ((t > 0.5) & (t < 0.58))
    blocks = known_state_blocks(t, known, 0.1, 0.5)
    assert [b.size for b in blocks] == [10, 10, 10, 5, 7]
    with pytest.raises(ValueError, match="drift mode must be one of"):
        apply_calibration(small_fit.calibration, small_sessions[0], "magic")
    with pytest.raises(ValueError, match="block_duration must be > 0"):
        ZeroTrackingParams(block_duration=0.0)


def test_offsets_at_many_times_follow_the_rate():
    """The batch prediction against its closed form: offset + rate (t - t_last), the rate
    fitted from a ramp of 0.01 V/s, and equal to the scalar prediction at each time."""
    tr = ZeroTracker(ZeroTrackingParams(measurement_noise=1e-4), 2)
    for t in np.arange(0.0, 30.0, 1.0):
        tr.update(t, np.array([0.01 * t, -0.5]))
    times = np.array([29.0, 35.0, 60.0])
    got = tr.offsets_at(times)
    assert got.shape == (3, 2)
    np.testing.assert_allclose(got[:, 0], 0.01 * times, atol=5e-3)  # V
    np.testing.assert_allclose(got[:, 1], -0.5, atol=2e-3)  # V
    np.testing.assert_allclose(got[2, 0] - got[1, 0], 0.01 * 25.0, rtol=0.05)  # the rate term
    for t, row in zip(times, got, strict=True):
        np.testing.assert_allclose(row, tr.offset_at(t), rtol=0, atol=1e-12)
