"""The fit on seeded data: split by session, model comparison, held-out accuracy."""

import numpy as np
import pytest

from ccrobot.sensing.fitting import FitOptions, fit_calibration, split_sessions
from ccrobot.sensing.metrics import error_metrics


def test_split_is_by_session():
    ids = [f"s{i}" for i in range(9)]
    split = split_sessions(ids)
    assert split["test"] == ("s6", "s7", "s8") and split["validation"] == ("s5",)
    assert split["train"] == ("s0", "s1", "s2", "s3", "s4")
    custom = split_sessions(ids, test=("s0",), validation=("s1",))
    assert "s0" not in custom["train"] and "s1" not in custom["train"]
    with pytest.raises(ValueError, match="not among the sessions"):
        split_sessions(ids, test=("s99",))
    with pytest.raises(ValueError, match="at least 3 sessions"):
        split_sessions(["a", "b"])


def test_fit_selects_a_hysteresis_aware_model_and_meets_the_target(small_fit):
    cal = small_fit.calibration
    cand = cal.selection["candidates"]
    # The data carry direction-dependent hysteresis: the features that see it must win.
    assert cand["linear_hyst"]["mean_abs_error_N"] < 0.8 * cand["linear"]["mean_abs_error_N"]
    assert cal.model_kind in ("linear_hyst", "mlp")
    tare = cal.metrics["tare"]["overall"]
    # Issue target over 0-9.5 N on held-out sessions: mean <= 0.10 N, max <= 0.35 N.
    assert tare["mean_abs_error_N"] <= 0.10
    assert tare["max_abs_error_N"] <= 0.35
    assert set(cal.metrics["tare"]["per_channel"]) == {f"C{c}" for c in range(1, 9)}
    assert cal.metrics["none"]["overall"]["mean_abs_error_N"] > tare["mean_abs_error_N"]


def test_test_sessions_do_not_influence_the_fit(small_sessions, small_fit_options):
    from dataclasses import replace

    opts = replace(small_fit_options, candidates=("linear",))
    a = fit_calibration(small_sessions, opts).calibration
    corrupted = list(small_sessions)
    s = corrupted[-1]  # session05 is a test session
    corrupted[-1] = replace(s, tension_ref=s.tension_ref + 3.0)
    b = fit_calibration(corrupted, opts).calibration
    assert a.sessions["test"] == ("session04", "session05")
    np.testing.assert_array_equal(a.network.weights[0], b.network.weights[0])


def test_fit_refuses_bad_sets(small_sessions):
    from dataclasses import replace

    with pytest.raises(ValueError, match="no tension_ref"):
        fit_calibration([replace(s, tension_ref=None) for s in small_sessions])
    with pytest.raises(ValueError, match="same number of gauge channels"):
        fit_calibration(
            [
                small_sessions[0],
                replace(
                    small_sessions[1],
                    counts=small_sessions[1].counts[:, :4],
                    status=None,
                    tension_ref=small_sessions[1].tension_ref[:, :4],
                    tension_true=None,
                ),
            ]
        )
    with pytest.raises(ValueError, match="candidates must be from"):
        FitOptions(candidates=("deep",))


def test_error_metrics_definitions():
    ref = np.array([[1.0, 2.0], [3.0, 20.0], [5.0, np.nan]])
    pred = np.array([[1.5, 1.0], [3.0, 0.0], [np.nan, 1.0]])
    m = error_metrics(pred, ref, (1, 5))
    assert m["per_channel"]["C1"] == {
        "mean_abs_error_N": 0.25,
        "max_abs_error_N": 0.5,
        "rmse_N": np.sqrt(0.125),
        "n_samples": 2,
    }
    assert m["per_channel"]["C5"]["n_samples"] == 1  # 20 N is above the 9.5 N range
    assert m["n_flagged"] == 1
    assert m["overall"]["max_abs_error_N"] == 1.0
