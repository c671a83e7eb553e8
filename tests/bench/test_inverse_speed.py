"""The machine-independent numbers of docs/control.md section 4 (the inverse's measurement
table): mean solves and met counts of the seeded targets that ``ccrobot.bench.inverse_speed``
times (the times themselves are measurements, labelled with the machine and load, and not
pinned). At the precision stated (0.01 solve -> +-0.005, 0.1 -> +-0.05)."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.bench.inverse_speed import measure_inverse, warm_targets
from ccrobot.control import InverseStatus, inverse


@pytest.fixture(scope="module")
def table():
    return measure_inverse("dual", repeats=1)["rows"]


@pytest.mark.parametrize(
    ("row", "solves", "precision", "met", "n"),
    [
        ("warm", 11.65, 0.005, 19, 20),
        ("cold", 17.5, 0.05, 19, 20),
        ("warm, carried Jacobian (circle)", 1.8, 0.05, 40, 40),
        ("scipy least_squares, warm", 15.0, 0.05, 20, 20),
        ("scipy least_squares, cold", 88.0, 0.05, 20, 20),
    ],
)
def test_table_solves_and_met_counts(table, row, solves, precision, met, n):
    r = table[row]
    assert r["mean_solves"] == pytest.approx(solves, abs=precision)
    assert (r["ok"], r["n"]) == (met, n)


def test_single_solves_and_met_counts():
    """docs/control.md: on single, 8.4 / 10.15 / 5.28 mean solves (warm, cold, circle)."""
    rows = measure_inverse("single", repeats=1, with_scipy=False)["rows"]
    assert rows["warm"]["mean_solves"] == pytest.approx(8.4, abs=0.05)
    assert rows["cold"]["mean_solves"] == pytest.approx(10.15, abs=0.005)
    assert rows["warm, carried Jacobian (circle)"]["mean_solves"] == pytest.approx(5.3, abs=0.05)
    assert all(r["ok"] == r["n"] for r in rows.values() if "n" in r)


def test_the_target_not_met_lies_past_the_strain_limit():
    """docs/control.md: the one warm target not met is strained past 8 % by its own tensions;
    the inverse stops at STRAIN_LIMIT 0.078 mm from it."""
    solver = ccrobot.Solver(ccrobot.load_robot("dual"))
    T0, states, targets = warm_targets(solver, 20, 0)
    rng = np.random.default_rng(0)  # the draws of warm_targets, repeated for T1
    for _ in range(20):
        rng.integers(8), rng.uniform(1, 4), rng.integers(8), rng.uniform(0, 2)
    T1 = np.clip(T0 + rng.normal(0, 0.15, size=T0.shape), 0.3, 10.0)
    out = inverse(solver, targets[12], previous=states[12], x0_tensions=T0[12])
    assert out.status == InverseStatus.STRAIN_LIMIT
    assert out.error_mm == pytest.approx(0.078, abs=0.0005)
    own = solver.solve(T1[12], previous=states[12])
    np.testing.assert_allclose(own.tip_position, targets[12], atol=1e-12)
    assert np.max(own.peak_strain) > solver.robot.material.strain_limit
