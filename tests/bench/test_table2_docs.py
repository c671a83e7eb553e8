"""One case of the documented Table 2 (docs/twin.md section 5), end to end: the
simulated B-0g session (truth rod, actuation, every sensor, seed 0) scored for the three core
models, with and without sensor noise, at the precision the table states (0.01 deg, 0.01 mm:
+-0.005). About 7 s; the rod models and the other cases are in the table2 run itself
(`ccrobot experiment table2`, 192 s), whose rates are machine-dependent measurements.
"""

from __future__ import annotations

import pytest

from ccrobot.bench.table2 import run_table2

# model: (angle mean, max [deg], pos mean, max [mm]) noisy; the same noise-free
B_0G = {
    "tbcm": ((1.21, 3.91, 0.31, 0.93), (0.71, 1.63, 0.07, 0.14)),
    "bcm_sm": ((1.20, 3.91, 0.31, 0.93), (0.71, 1.64, 0.07, 0.14)),
    "eb_sm": ((1.04, 4.93, 0.26, 0.75), (1.27, 3.19, 0.19, 0.58)),
}
KEYS = ("angle_mean_deg", "angle_max_deg", "pos_mean_mm", "pos_max_mm")


@pytest.fixture(scope="module")
def run():
    return run_table2(cases=("B-0g",), models=tuple(B_0G), noise_free=True)


@pytest.mark.parametrize("model", list(B_0G))
def test_b_0g_rows_are_the_documented_ones(run, model):
    noisy = {r["model"]: r for r in run.rows}[model]
    free = {r["model"]: r for r in run.rows_noise_free}[model]
    assert noisy["n_samples"] == 361 and noisy["n_failed"] == 0 and noisy["n_unscored"] == 0
    assert free["n_samples"] == 36 and free["n_failed"] == 0  # the truth knots
    for row, expected in ((noisy, B_0G[model][0]), (free, B_0G[model][1])):
        for key, value in zip(KEYS, expected, strict=True):
            assert row[key] == pytest.approx(value, abs=0.005), (key, row[key])
