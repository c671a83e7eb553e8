"""The Dahl-operator features and the ``quad_hyst`` calibration kind: a readable reference
loop for the compiled operators, the exponential branch in closed form, the deadband at rest,
the quadratic terms, the file round trip and the streaming path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ccrobot.sensing.calibration import checksum_of, load_calibration, save_calibration
from ccrobot.sensing.features import FeatureSpec, features_from_volts
from ccrobot.sensing.fitting import FitOptions, fit_calibration, quadratic_signal_powers
from ccrobot.sensing.inference import TensionEstimator, estimate_tensions
from ccrobot.sensing.least_squares import LinearPipeline
from ccrobot.sensing.network import evaluate_network

DAHL = FeatureSpec(dahl_closures=(0.25, 0.5, 1.0), dahl_deadband=0.002)


def _dahl_reference(spec: FeatureSpec, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(n, channels, closures) the Dahl features, one sample at a time in plain Python."""
    tau = 1.0 / (2.0 * math.pi * spec.prefilter_cutoff)
    n, m = v.shape
    out = np.zeros((n, m, len(spec.dahl_closures)))
    for j in range(m):
        f = g = v[0, j]
        h = [0.0] * len(spec.dahl_closures)
        for i in range(1, n):
            f += (v[i, j] - f) * (1.0 - math.exp(-(t[i] - t[i - 1]) / tau))
            g_new = min(max(g, f - spec.dahl_deadband), f + spec.dahl_deadband)
            step, g = g_new - g, g_new
            for k, c in enumerate(spec.dahl_closures):
                if step != 0.0:
                    s = math.copysign(1.0, step)
                    h[k] = s + (h[k] - s) * math.exp(-abs(step) / c)
                out[i, j, k] = h[k]
    return out


def test_dahl_features_equal_the_reference_loop():
    rng = np.random.default_rng(3)
    t = np.arange(3000) / 1000.0
    v = np.cumsum(rng.normal(0, 0.01, (3000, 4)), axis=0) + 2.0 + rng.normal(0, 0.003, (3000, 4))
    feats = features_from_volts(DAHL, v, t)
    ref = _dahl_reference(DAHL, v, t)
    n0 = 2 + 2 * (len(DAHL.play_widths) + len(DAHL.creep_time_constants))
    for b in range(2):
        for j in range(2):
            got = feats[:, b, n0 + j :: 2]
            np.testing.assert_allclose(got, ref[:, 2 * b + j, :], rtol=0, atol=1e-12)
    assert DAHL.n_features == 18 and DAHL.names()[n0 : n0 + 2] == ["dahl0.25V_1", "dahl0.25V_2"]


def test_dahl_branch_is_the_exponential_of_the_travelled_signal():
    """From the virgin state, a rise of dv and a hold (the prefilter settled): D = 1 -
    exp(-(dv - deadband) / c) (the deadband's input lags the rise by its half-width); then
    a fall of dv: the input turns once the signal is a full deadband below it, so D = -1 +
    (D_top + 1) exp(-(dv - 2 deadband) / c)."""
    t = np.arange(4000) / 1000.0
    dv = 0.6
    up = np.clip((t - 0.2) / 0.5, 0, 1) * dv
    down = np.clip((t - 2.0) / 0.5, 0, 1) * dv
    v = np.column_stack([1.0 + up - down, np.full(t.size, 1.0)])
    d = features_from_volts(DAHL, v, t)[:, 0, -6::2]  # gauge 1's three Dahl features
    c = np.array(DAHL.dahl_closures)
    top = 1.0 - np.exp(-(dv - DAHL.dahl_deadband) / c)
    np.testing.assert_allclose(d[1990], top, atol=1e-9)
    fall = dv - 2 * DAHL.dahl_deadband
    np.testing.assert_allclose(d[-1], -1.0 + (top + 1.0) * np.exp(-fall / c), atol=1e-9)
    assert np.all(features_from_volts(DAHL, v, t)[:, 0, -5::2] == 0.0)  # gauge 2 never moved


def test_dahl_holds_its_state_under_noise_inside_the_deadband():
    rng = np.random.default_rng(0)
    t = np.arange(5000) / 1000.0
    v = 1.0 + 0.3 * np.clip(t - 0.5, 0, 1)[:, None] * np.ones((1, 2))
    v[2000:] += rng.uniform(-0.0015, 0.0015, (3000, 2))  # at rest: less than the deadband
    d = features_from_volts(DAHL, v, t)[:, 0, -6::2]
    # the deadband's input follows the noise only to its first extremes (< 1 mV here), then
    # holds: the state settles within a second of rest and stays
    assert np.ptp(d[2000:], axis=0).max() < 1e-3 and np.ptp(d[3500:], axis=0).max() == 0.0
    bare = FeatureSpec(dahl_closures=(0.25,), dahl_deadband=1e-5)  # no deadband: it wanders
    assert np.ptp(features_from_volts(bare, v, t)[3500:, 0, -2]) > 0.1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"dahl_closures": (0.0,)}, "dahl_closures"), ({"dahl_deadband": -1.0}, "dahl_deadband")],
)
def test_bad_dahl_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FeatureSpec(**kwargs)


def test_linear_pipeline_with_powers_fits_the_quadratic_terms():
    rng = np.random.default_rng(1)
    x = rng.normal(0, 1, (400, 5)) * [1.0, 2.0, 0.5, 1.0, 3.0] + [1.0, 0.0, 2.0, 0.0, 0.0]
    powers = quadratic_signal_powers(5)
    assert powers.shape == (7, 5) and powers[5].tolist() == [2, 0, 0, 0, 0]
    pipe = LinearPipeline(powers).fit(x, np.zeros((400, 1)))
    z = (x - pipe.named_steps["scale"].mean_) / pipe.named_steps["scale"].scale_
    y = (z @ [0.3, -1.0, 0.2, 0.0, 0.5] + 0.7 * z[:, 0] ** 2 - 0.2 * z[:, 1] ** 2 + 1.5)[:, None]
    pipe.fit(x, y)
    np.testing.assert_allclose(pipe.predict(x), y, atol=1e-10)
    np.testing.assert_allclose(pipe.named_steps["model"].coef_[0, 5:], [0.7, -0.2], atol=1e-10)
    with pytest.raises(ValueError, match="two gauge signals"):
        quadratic_signal_powers(1)


@pytest.fixture(scope="module")
def quad_fit(small_sessions):
    opts = FitOptions(candidates=("quad_hyst",), features=DAHL, decimation=4)
    return fit_calibration(small_sessions, opts)


def test_quad_hyst_network_equals_its_fit(quad_fit, small_sessions):
    cal = quad_fit.calibration
    assert cal.model_kind == "quad_hyst" and cal.features == DAHL
    s = small_sessions[4]
    feats = features_from_volts(cal.features, s.counts[:800] * (10.0 / 32767), s.time[:800])
    ours = evaluate_network(cal.network, feats)
    for b, fit in enumerate(quad_fit.bracket_fits):
        np.testing.assert_allclose(ours[:, b, :], fit.predict_tension(feats[:, b, :]), atol=1e-9)


def test_quad_hyst_file_round_trip_and_files_without_dahl_keys(quad_fit, small_sessions, tmp_path):
    cal = quad_fit.calibration
    path = tmp_path / "cal.json"
    save_calibration(cal, path)
    back = load_calibration(path)
    assert back.features == cal.features and back.model_kind == "quad_hyst"
    np.testing.assert_array_equal(back.network.powers, cal.network.powers)
    # a file written before the Dahl features (no such keys) reads as none
    old = fit_calibration(small_sessions[:3], FitOptions(candidates=("linear",))).calibration
    save_calibration(old, path)
    doc = json.loads(path.read_text())
    for key in ("dahl_closures_V", "dahl_deadband_V"):
        doc["features"].pop(key)
    doc["checksum"]["sha256"] = checksum_of(doc)
    path.write_text(json.dumps(doc))
    assert load_calibration(path).features == old.features


def test_quad_hyst_streaming_step_equals_batch(quad_fit, small_sessions):
    cal = quad_fit.calibration
    s = small_sessions[3]
    n = 1200
    offset = np.linspace(-0.01, 0.02, cal.n_channels)
    batch = estimate_tensions(cal, s.counts[:n], s.time[:n], status=s.status[:n], offset=offset)
    est = TensionEstimator(cal, offset=offset)
    stream = np.array([est.step(s.counts[i], s.time[i], s.status[i]) for i in range(n)])
    np.testing.assert_allclose(stream, batch.tension, rtol=0, atol=1e-9)  # N
