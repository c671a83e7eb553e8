"""The fast paths agree with scikit-learn's own predict, and with each other."""

import numpy as np
import pytest

from ccrobot.sensing.el3164 import FLAG_NAN, FLAG_SATURATED, STATUS_ERROR, voltage_from_counts
from ccrobot.sensing.features import FeatureSpec, features_from_volts
from ccrobot.sensing.fitting import FitOptions, fit_calibration
from ccrobot.sensing.inference import TensionEstimator, estimate_tensions, tensions_from_features
from ccrobot.sensing.network import evaluate_network, network_kernel, pack_network


def _features(cal, session, n=3000):
    return features_from_volts(
        cal.features,
        voltage_from_counts(session.counts[:n]),
        session.time[:n],
        cal.tare_reference * 0.0,
    )


@pytest.fixture(scope="module")
def small_kinds(small_sessions):
    # One tiny fit per model kind, for the export checks.
    out = {}
    for kind in ("linear", "poly3", "mlp"):
        opts = FitOptions(candidates=(kind,), hidden_layer_sizes=(8, 8), max_iter=40, decimation=4)
        out[kind] = fit_calibration(small_sessions[:3], opts)
    return out


@pytest.mark.parametrize("kind", ["linear", "poly3", "mlp"])
def test_numpy_network_equals_sklearn_predict(small_kinds, small_sessions, kind):
    result = small_kinds[kind]
    cal = result.calibration
    assert cal.model_kind == kind
    feats = _features(cal, small_sessions[4])
    ours = evaluate_network(cal.network, feats)
    for b, fit in enumerate(result.bracket_fits):
        theirs = fit.predict_tension(feats[:, b, :])
        np.testing.assert_allclose(ours[:, b, :], theirs, rtol=0, atol=1e-9)  # N


@pytest.mark.parametrize("kind", ["linear", "poly3", "mlp"])
def test_compiled_network_equals_numpy(small_kinds, small_sessions, kind):
    cal = small_kinds[kind].calibration
    feats = _features(cal, small_sessions[4], n=200)
    p = pack_network(cal.network)
    buf = np.zeros((2, p.max_width))
    out = np.empty((cal.layout.n_brackets, 2))
    ref = evaluate_network(cal.network, feats)
    for i in range(0, 200, 17):
        network_kernel(
            feats[i], p.input_mean, p.input_scale, p.powers, p.identity_expansion, p.flat,
            p.sizes, p.activation_code, p.output_mean, p.output_scale, buf, out,
        )  # fmt: skip
        np.testing.assert_allclose(out, ref[i], rtol=0, atol=1e-9)


def test_streaming_step_equals_batch(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    n = 1500
    offset = np.linspace(-0.01, 0.02, cal.n_channels)
    batch = estimate_tensions(cal, s.counts[:n], s.time[:n], status=s.status[:n], offset=offset)
    est = TensionEstimator(cal, offset=offset)
    stream = np.array([est.step(s.counts[i], s.time[i], s.status[i]) for i in range(n)])
    np.testing.assert_allclose(stream, batch.tension, rtol=0, atol=1e-9)  # N


def test_batch_shapes_and_single_sample(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    feats = _features(cal, s, n=10)
    np.testing.assert_allclose(
        tensions_from_features(cal, feats[3]), tensions_from_features(cal, feats)[3], atol=1e-12
    )
    # Output in ascending cable order: bracket 1's pair lands in columns C1 and C5.
    pairs = evaluate_network(cal.network, feats)
    np.testing.assert_allclose(tensions_from_features(cal, feats)[:, [0, 4]], pairs[:, 0, :])


def test_flagged_samples_give_nan_for_their_bracket_only(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    counts = np.array(s.counts[:50])
    status = np.array(s.status[:50])
    counts[10, 0] = np.nan  # bracket 1 (C1, C5)
    counts[20, 3] = 0x7FFF  # bracket 2 (C2, C6)
    status[30, 7] |= STATUS_ERROR  # bracket 4 (C4, C8)
    est = estimate_tensions(cal, counts, s.time[:50], status=status)
    bad = np.isnan(est.tension)
    assert bad[10].tolist() == [True, False, False, False, True, False, False, False]
    assert bad[20].tolist() == [False, True, False, False, False, True, False, False]
    assert bad[30].tolist() == [False, False, False, True, False, False, False, True]
    assert bad.sum() == 6
    assert est.flags[10, 0] == FLAG_NAN and est.flags[20, 1] == FLAG_SATURATED
    # The streaming path flags the same samples.
    stream = TensionEstimator(cal)
    got = np.array([stream.step(counts[i], s.time[i], status[i]) for i in range(50)])
    np.testing.assert_array_equal(np.isnan(got), bad)


def test_wrong_channel_count_and_time(small_fit):
    cal = small_fit.calibration
    with pytest.raises(ValueError, match=r"counts must have shape \(n_samples, 8\)"):
        estimate_tensions(cal, np.zeros((5, 4)), np.arange(5.0))
    est = TensionEstimator(cal)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        est.step(np.zeros(6), 0.0)
    est.step(np.full(8, 5000.0), 1.0)
    with pytest.raises(ValueError, match="time must increase"):
        est.step(np.full(8, 5000.0), 1.0)


def test_features_do_not_depend_on_offset_except_signals():
    rng = np.random.default_rng(0)
    t = np.arange(500) / 100.0
    v = 2.0 + np.cumsum(rng.normal(0, 0.01, (500, 4)), axis=0)
    spec = FeatureSpec()
    a = features_from_volts(spec, v, t)
    b = features_from_volts(spec, v, t, offset=np.array([0.1, -0.2, 0.3, 0.0]))
    np.testing.assert_allclose(a[..., 2:], b[..., 2:], atol=1e-15)
    np.testing.assert_allclose(a[:, 0, 0] - b[:, 0, 0], 0.1, atol=1e-12)
    # Play operator output stays within its width.
    w = spec.play_widths
    for k, width in enumerate(w):
        assert np.all(np.abs(a[..., 2 + 2 * k : 4 + 2 * k]) <= width + 1e-12)


def test_bench_inference_reports_its_figures(small_fit):
    from ccrobot.bench.inference import bench_inference

    out = bench_inference(small_fit.calibration, n_single=50, n_batch=500, repeats=1)
    assert out["n_channels"] == 8 and out["model_kind"] == small_fit.calibration.model_kind
    assert out["single_sample_latency_us"] > 0 and out["batch_throughput_samples_per_s"] > 0
