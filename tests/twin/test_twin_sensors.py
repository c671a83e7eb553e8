"""Each sensor model's statistics against its specification."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin import sensors
from ccrobot.twin.sensors import EncoderSpec, Nano17Spec, TrackerSpec


def test_encoder_quantisation():
    spec = EncoderSpec()
    assert spec.resolution == pytest.approx(2 * np.pi * 4e-3 / (2048 * 12))  # m per count
    travel = np.linspace(0, 3.2e-3, 4001)[:, None] * np.ones(4)
    meas, counts = sensors.measure_encoder(travel, spec, np.random.default_rng(0))
    assert np.max(np.abs(meas - travel)) <= spec.resolution / 2 + 1e-15  # m
    np.testing.assert_allclose(meas, counts * spec.resolution)
    ideal, _ = sensors.measure_encoder(travel, spec, None)
    np.testing.assert_array_equal(ideal, travel)


def test_nano17_resolution_noise_and_saturation():
    spec = Nano17Spec(
        bias_force_rms=0.0, bias_torque_rms=0.0, drift_force_rms=0.0, drift_torque_rms=0.0
    )
    n = 40000
    t = np.arange(n) / 1000.0
    w = np.tile([0.3, -0.2, -5.0, 1e-3, -2e-3, 0.0], (n, 1))
    w[-10:, 2] = -20.0  # beyond the 17 N Fz range
    read, sat, _ = sensors.measure_wrench(w, t, spec, np.random.default_rng(1))
    steps = read / spec.resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # whole counts
    assert sat[-10:, 2].all() and not sat[:-10].any()
    assert np.all(read[-10:, 2] >= -17.0 - spec.force_resolution)  # clipped to the range
    err = (read[:-10] - w[:-10]) / spec.resolution
    expected = np.sqrt(spec.noise_counts**2 + 1 / 12)  # counts: noise + quantisation
    std = err.std(axis=0)
    # 99.9 % band of a sample std with n = 40000: +-3.3/sqrt(2n) = +-1.2 %; allow 3 %
    np.testing.assert_allclose(std, expected, rtol=0.03)


def test_nano17_bias_drift_rate():
    spec = Nano17Spec()
    t = np.arange(0, 60.0, 0.01)
    slopes = []
    for seed in range(300):
        _, _, bias = sensors.measure_wrench(
            np.zeros((t.size, 6)), t, spec, np.random.default_rng(seed)
        )
        slopes.append((bias[-1] - bias[0]) / (t[-1] - t[0]))
    s = np.array(slopes).std(axis=0)
    # std of 300 draws: +-3.3/sqrt(600) = 13 % at 99.9 %; allow 15 %
    np.testing.assert_allclose(s[:3], spec.drift_force_rms, rtol=0.15)  # N/s
    np.testing.assert_allclose(s[3:], spec.drift_torque_rms, rtol=0.15)  # N m/s


def test_tracker_noise():
    spec = TrackerSpec()
    n = 20000
    T = np.tile(np.eye(4), (n, 1, 1))
    meas = sensors.measure_tip_pose(T, spec, np.random.default_rng(2))
    np.testing.assert_allclose(meas[:, :3, 3].std(axis=0), spec.position_noise, rtol=0.03)
    from scipy.spatial.transform import Rotation

    rv = Rotation.from_matrix(meas[:, :3, :3]).as_rotvec()
    np.testing.assert_allclose(rv.std(axis=0), spec.orientation_noise, rtol=0.03)  # rad
    np.testing.assert_array_equal(sensors.measure_tip_pose(T, spec, None), T)


def test_tension_chain_error_matches_the_paper_scale():
    t = np.arange(0, 12.0, 1e-3)
    ramp = np.clip((t - 2.0) / 8.0, 0, None) * 8.0
    true = np.full((t.size, 8), 0.3)
    true[:, 0] += ramp
    true[:, 1] += 0.5 * ramp
    known = t < 1.9
    est, counts, status = sensors.measure_tensions(
        true, t, known, true[0], np.random.default_rng(4)
    )
    assert counts.shape == (t.size, 8) and status.shape == (t.size, 8)
    err = np.abs(est - true)
    # the paper: 0.12 N mean, 0.4 N max over 0-9.5 N; the simulated chain + linear fit must be
    # of that order (mean in [0.02, 0.3] N)
    assert 0.02 < np.nanmean(err) < 0.3
    ideal, c0, _ = sensors.measure_tensions(true, t, known, true[0], None)
    assert c0 is None
    np.testing.assert_array_equal(ideal, true)


def _stepped(sensor, inputs, times):
    """Feed a sensor one sample at a time; stack its readings like a trajectory call."""
    out = [sensor.step(x, t) for x, t in zip(inputs, times, strict=True)]
    if isinstance(out[0], tuple):
        return tuple(np.array([o[k] for o in out]) for k in range(len(out[0])))
    return np.array(out)


def _assert_same(a, b):
    a = a if isinstance(a, tuple) else (a,)
    b = b if isinstance(b, tuple) else (b,)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)  # bitwise: the same draws in the same order


def test_stepped_sensors_equal_the_trajectory_with_the_same_seed():
    rng = np.random.default_rng(11)
    n = 300
    t = 1.0 + np.arange(n) / 1000.0
    travel = np.cumsum(rng.normal(0, 1e-5, (n, 4)), axis=0)
    wrench = np.tile([0.3, -0.2, -5.0, 1e-3, -2e-3, 0.0], (n, 1)) + rng.normal(0, 1, (n, 6))
    wrench[-5:, 2] = -20.0  # saturates
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = rng.normal(0, 0.01, (n, 3))
    tension = np.full((n, 8), 0.3)
    tension[:, 0] += np.linspace(0, 6, n)
    tension[:, 5] += np.linspace(0, 2, n)
    cases = [
        (lambda r: sensors.Encoder(rng=r), travel),
        (lambda r: sensors.Nano17(rng=r), wrench),
        (lambda r: sensors.Tracker(rng=r), T),
        (lambda r: sensors.GaugeChain(rng=r), tension),
    ]
    for make, x in cases:
        for seed in (5, None):
            rng_a = None if seed is None else np.random.default_rng(seed)
            rng_b = None if seed is None else np.random.default_rng(seed)
            _assert_same(make(rng_a).measure(x, t), _stepped(make(rng_b), x, t))
    # pieces of any length give the same as one call (hysteresis, drift and toggle carry over)
    a = sensors.GaugeChain(rng=np.random.default_rng(9))
    b = sensors.GaugeChain(rng=np.random.default_rng(9))
    whole = a.measure(tension, t)
    parts = [b.measure(tension[i:j], t[i:j]) for i, j in ((0, 7), (7, 8), (8, 300))]
    _assert_same(whole, tuple(np.concatenate([p[k] for p in parts]) for k in range(2)))


def test_trajectory_forms_keep_the_table2_draws():
    """measure_encoder / measure_wrench are Encoder / Nano17; the gauge chain's counts of a
    GaugeChain follow the same model as measure_tensions (same noise level)."""
    n = 2000
    t = np.arange(n) / 1000.0
    w = np.zeros((n, 6))
    r1, b1, _ = sensors.measure_wrench(w, t, rng=np.random.default_rng(3))
    r2, b2, _ = sensors.Nano17(rng=np.random.default_rng(3)).measure(w, t)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(b1, b2)
    true = np.full((n, 8), 0.3)
    _, c_old, s_old = sensors.measure_tensions(true, t, t < 1.0, true[0], np.random.default_rng(4))
    c_new, s_new = sensors.GaugeChain(rng=np.random.default_rng(4)).measure(true, t)
    # the toggle bit alternates identically; the bridge noise has the same spread per channel
    np.testing.assert_array_equal(s_old, s_new)
    np.testing.assert_allclose(
        np.diff(c_new.astype(float), axis=0).std(0), np.diff(c_old.astype(float), axis=0).std(0),
        rtol=0.15,  # two std estimates from 2000 samples: +-3.3/sqrt(2000) = 7 % each at 99.9 %
    )


def test_tension_noise_from_errors_recovers_a_known_model():
    """Errors drawn as floor + rel x load per cable plus a common gain error: the fit gives
    floor, rel and common back (to 10 %, 15 %, 15 %: 200 000 samples)."""
    from ccrobot.twin.tension_noise import tension_noise_from_errors

    rng = np.random.default_rng(3)
    n = 200_000
    load = rng.uniform(0, 5, (n, 8))  # N
    indep = (0.03 + 0.01 * load) * rng.normal(size=(n, 8))
    common = 0.02 * load * rng.normal(size=(n, 1))
    fit = tension_noise_from_errors(indep + common, load)
    assert fit["tension_floor"] == pytest.approx(0.03, rel=0.1)
    assert fit["tension_rel"] == pytest.approx(0.01, rel=0.15)
    assert fit["tension_common"] == pytest.approx(0.02, rel=0.15)
    with pytest.raises(ValueError, match="need >= 100"):
        tension_noise_from_errors(np.zeros((5, 8)), np.zeros((5, 8)))


def test_tension_noise_from_errors_recovers_the_pair_correlation_and_takes_off_the_reference():
    """Errors drawn with the two cables of each bracket correlated -0.7 (own part 25 mN),
    measured against a reference with 20 mN of white noise: the fit gives the own floor
    without the reference's noise (to 5 %) and the pair correlation (to 0.03); left in, the
    reference would make the floor 32 mN and the correlation about -0.43."""
    from ccrobot.twin.tension_noise import tension_noise_from_errors

    rng = np.random.default_rng(5)
    n, rho, own, ref = 100_000, -0.7, 0.025, 0.02
    pairs = ((0, 4), (1, 5), (2, 6), (3, 7))
    z = rng.normal(size=(n, 8))
    e = np.empty((n, 8))
    for a, b in pairs:
        e[:, a] = own * z[:, a]
        e[:, b] = own * (rho * z[:, a] + np.sqrt(1 - rho**2) * z[:, b])
    e += ref * rng.normal(size=(n, 8))
    load = rng.uniform(0, 3, (n, 8))  # N (no growth with it here)
    fit = tension_noise_from_errors(e, load, reference_std=ref, pairs=pairs)
    assert fit["tension_floor"] + 1.5 * fit["tension_rel"] == pytest.approx(own, rel=0.05)
    assert fit["tension_pair_correlation"] == pytest.approx(rho, abs=0.03)
    assert fit["tension_common"] == pytest.approx(0.0, abs=0.003)
    assert fit["tension_pairs"] == pairs
    raw = tension_noise_from_errors(e, load, pairs=pairs)
    assert raw["tension_floor"] + 1.5 * raw["tension_rel"] == pytest.approx(0.032, rel=0.05)
    assert raw["tension_pair_correlation"] == pytest.approx(rho * own**2 / (own**2 + ref**2),
                                                            abs=0.03)  # fmt: skip


def test_tension_noise_from_errors_recovers_the_drift_since_the_tare():
    """Errors whose own part grows as hypot(20 mN, 1 mN/s x elapsed) over 0-30 s: the fit
    gives the drift rate (to 5 %) and the floor without it (to 5 %); without the times the
    drift is 0 and the floor takes the session's average."""
    from ccrobot.twin.tension_noise import tension_noise_from_errors

    rng = np.random.default_rng(6)
    n = 120_000
    t = rng.uniform(0.0, 30.0, n)  # s
    sd = np.hypot(0.02, 1e-3 * t)  # N
    e = sd[:, None] * rng.normal(size=(n, 8))
    load = rng.uniform(0, 3, (n, 8))
    fit = tension_noise_from_errors(e, load, elapsed=t)
    assert fit["tension_drift"] == pytest.approx(1e-3, rel=0.05)  # N/s
    assert fit["tension_floor"] + 1.5 * fit["tension_rel"] == pytest.approx(0.02, rel=0.05)
    plain = tension_noise_from_errors(e, load)
    assert plain["tension_drift"] == 0.0
    assert plain["tension_floor"] + 1.5 * plain["tension_rel"] > 0.025  # N


def test_tension_white_from_errors_splits_the_white_part_from_the_slow():
    """Held-out errors drawn as 8 mN of white noise per sample plus 15 mN of a slow part
    (AR(1), correlation 0.999 over one sample: ~1 s), measured against a reference with
    20 mN of white noise, in four sessions of 20 000 samples: the white part comes back to
    5 % (the slow part adds (1 - 0.999) x 15^2 mN^2 to half the mean squared step, the
    estimate's own sd is about 1 %); the errors' total spread (25 mN) would not. A slow part
    alone gives under 1.5 mN (sqrt(0.001) x 15 mN = 0.5 mN from its steps, the rest the
    sampling of the reference's 20 mN over 20 000 steps)."""
    from ccrobot.twin.tension_noise import tension_white_from_errors

    rng = np.random.default_rng(7)
    white, slow, ref, phi = 0.008, 0.015, 0.02, 0.999

    def session(n=20_000, white=white):
        s = np.empty((n, 8))
        s[0] = slow * rng.normal(size=8)
        kick = slow * np.sqrt(1 - phi**2) * rng.normal(size=(n, 8))
        for k in range(1, n):
            s[k] = phi * s[k - 1] + kick[k]
        return s + white * rng.normal(size=(n, 8)) + ref * rng.normal(size=(n, 8))

    errors = [session() for _ in range(4)]
    assert tension_white_from_errors(errors, reference_std=ref) == pytest.approx(white, rel=0.05)
    assert np.std(np.concatenate(errors)) > 0.022  # the total: white, slow and reference
    errors[1][100] = np.nan  # a NaN sample: its two steps are left out
    assert tension_white_from_errors(errors, reference_std=ref) == pytest.approx(white, rel=0.05)
    only_slow = tension_white_from_errors([session(white=0.0)], reference_std=ref)
    assert only_slow < 0.0015
    with pytest.raises(ValueError, match="need >= 100"):
        tension_white_from_errors([np.zeros((5, 8))])
