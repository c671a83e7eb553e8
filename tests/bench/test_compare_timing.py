"""`ccrobot compare` rates: each model timed over at least MIN_SOLVES solves or MIN_SECONDS,
whichever comes first, by repeating the same sweep (the poses of the first sweep)."""

from __future__ import annotations

import numpy as np

from ccrobot.bench.compare import (
    MIN_SECONDS,
    MIN_SOLVES,
    compare_models,
    default_cases,
    model_table,
    run_case,
    timing_note,
)


def test_one_sweep_by_default_and_repeats_until_enough_solves():
    case = default_cases()[0]
    robots: dict = {}
    once = run_case("tbcm", case, 2, robots)
    assert once.n_timed == 2 and once.rate_hz == 2 / once.seconds
    many = run_case("tbcm", case, 2, robots, min_solves=MIN_SOLVES, min_seconds=MIN_SECONDS)
    assert many.n_timed % 2 == 0
    assert many.n_timed >= MIN_SOLVES or many.seconds >= MIN_SECONDS
    assert many.n_timed - 2 < MIN_SOLVES  # it stopped at the first sweep past the bar
    assert many.rate_hz == many.n_timed / many.seconds
    np.testing.assert_array_equal(many.tip, once.tip)  # the poses: the same sweep
    np.testing.assert_array_equal(many.status, once.status)


def test_a_one_second_bar_stops_a_slow_model_before_its_hundred_solves():
    case = default_cases()[0]
    slow = run_case("tbcm", case, 2, {}, min_solves=10**9, min_seconds=0.05)
    assert slow.seconds >= 0.05 and slow.n_timed < 10**9


def test_compare_models_reports_progress_and_how_it_timed():
    calls = []
    runs = compare_models(
        ("tbcm", "bcm_sm"), default_cases()[:1], 2, progress=lambda d, n: calls.append((d, n))
    )
    assert calls == [(1, 2), (2, 2)]
    rows = model_table(runs)
    assert all(r["timed_solves"] >= MIN_SOLVES or r["timed_s"] >= MIN_SECONDS for r in rows)
    assert "repeated to >= 100 solves or >= 1 s" in timing_note(runs)
