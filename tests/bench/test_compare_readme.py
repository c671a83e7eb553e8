"""The model comparison's documented numbers (docs/baselines.md "The comparison", first table): the top
level's tip angle of tbcm / crm_sm / crm and the max tip differences over the 10-level sweep,
for the six cases docs/baselines.md lists, at the precision it states (0.1 deg -> +-0.05 deg; 0.01 mm
-> +-0.005 mm; 0.0001 mm -> +-0.00005 mm). The rates of that table are machine-dependent
measurements (labelled so in docs/baselines.md) and not pinned.
"""

from __future__ import annotations

import pytest

from ccrobot.bench.compare import compare_models, default_cases, model_table, pair_table

# case: (tip angle tbcm, crm_sm, crm [deg]), (tbcm-crm_sm max [mm], [deg]),
#       tbcm-bcm_sm max [mm], tbcm-eb_sm max [mm]
README = {
    "A-0g-load": ((22.5, 22.7, 18.0), (0.04, 0.2), 0.0002, 0.08),
    "A-25g-load": ((13.1, 13.3, 12.8), (0.02, 0.2), 0.0008, 0.03),
    "B-0g-load": ((23.1, 23.3, 18.1), (0.04, 0.2), 0.0009, 0.08),
    "C-0g-load": ((33.5, 33.8, 33.6), (0.14, 0.3), 0.0004, 0.23),
    "C-25g-load": ((6.5, 6.6, 6.6), (0.10, 0.2), 0.0018, 0.04),
    "C-0g-unload": ((41.2, 41.6, 40.1), (0.17, 0.4), 0.0007, 0.36),
}
MODELS = ("tbcm", "bcm_sm", "eb_sm", "crm", "crm_sm")


@pytest.fixture(scope="module")
def runs():
    cases = [c for c in default_cases() if c.name in README]
    assert len(cases) == len(README)
    return compare_models(MODELS, cases, steps=10)


def _decimals(x):
    text = f"{x!r}"
    return len(text.split(".")[1]) if "." in text else 0


def _pinned(x):
    """pytest.approx at the stated precision: half a unit of the last digit given."""
    return pytest.approx(x, abs=0.5 * 10 ** -_decimals(x) + 1e-12)


@pytest.mark.parametrize("case", list(README))
def test_readme_comparison_table(runs, case):
    angles, (d_pos, d_ang), d_bcm, d_eb = README[case]
    rows = {r["model"]: r for r in model_table(runs) if r["case"] == case}
    assert all(r["n_converged"] == 10 for r in rows.values())  # every level of every model
    for model, angle in zip(("tbcm", "crm_sm", "crm"), angles, strict=True):
        assert rows[model]["tip_angle_deg"] == _pinned(angle), model
    pairs = {(p["model_a"], p["model_b"]): p for p in pair_table(runs) if p["case"] == case}
    rod = pairs[("tbcm", "crm_sm")]
    assert rod["pos_diff_max_mm"] == _pinned(d_pos)
    assert rod["angle_diff_max_deg"] == _pinned(d_ang)
    assert pairs[("tbcm", "bcm_sm")]["pos_diff_max_mm"] == _pinned(d_bcm)
    assert pairs[("tbcm", "eb_sm")]["pos_diff_max_mm"] == _pinned(d_eb)
