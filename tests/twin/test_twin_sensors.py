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
