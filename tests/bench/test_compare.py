"""The model comparison (``ccrobot.bench.compare``): its cases and its tables."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from ccrobot.bench.compare import Case, compare_models, default_cases, write_comparison


def test_default_cases_cover_planes_loads_directions():
    names = {c.name for c in default_cases()}
    assert len(names) == 12
    assert {"A-0g-load", "B-25g-unload", "C-25g-load"} <= names


def test_compare_writes_tables(tmp_path):
    cases = [Case("A-25g-unload", "single", (2.0, 0, 0, 0, 0, 0, 0, 0), (-0.245, 0, 0), True)]
    runs = compare_models(("tbcm", "crm_sm"), cases, steps=2)
    paths = write_comparison(runs, tmp_path, figures=False)
    rows = list(csv.DictReader(paths["csv"].open()))
    assert len(rows) == 2 and {"model", "case", "rate_hz"} <= set(rows[0])
    assert all(float(r["rate_hz"]) > 0 and r["n_converged"] == "2" for r in rows)
    # the tables hold the runs' own numbers: the top level's tip (the unloading sweep ends at
    # the lowest level, so the top is the first solve) and the pairwise differences
    for row, run in zip(rows, runs, strict=True):
        assert row["model"] == run.model and row["case"] == "A-25g-unload"
        top = run.tip[0]
        assert list(run.levels) == [1.0, 0.5]
        assert float(row["tip_x_mm"]) == pytest.approx(top[0, 3] * 1e3, rel=1e-5)  # [mm], 6 digits
        angle = np.degrees(np.arccos(np.clip(top[2, 2], -1, 1)))
        assert float(row["tip_angle_deg"]) == pytest.approx(angle, rel=1e-5)  # [deg]
    (pair,) = list(csv.DictReader((tmp_path / "compare_pairs.csv").open()))
    dist = np.linalg.norm(runs[0].tip[:, :3, 3] - runs[1].tip[:, :3, 3], axis=-1) * 1e3
    assert float(pair["pos_diff_max_mm"]) == pytest.approx(dist.max(), rel=1e-5)
    assert float(pair["pos_diff_mean_mm"]) == pytest.approx(dist.mean(), rel=1e-5)
    # and the two models agree on this small case (0.03 mm at most over the sweep)
    assert dist.max() < 0.05


def test_matched_accuracy_reports_error_rate_and_ratio(tmp_path):
    from ccrobot.bench.matched import TARGET_MM, matched_comparison, matched_rows, write_matched

    cases = [Case("A-0g-load", "single", (3.0, 0, 0, 0, 0, 0, 0, 0))]
    runs = matched_comparison(cases, ("tbcm", "crm_sm"), steps=2, quick=True)
    assert {r.model for r in runs} == {"tbcm", "crm_sm"}
    for r in runs:
        assert r.matched and 0 <= r.error_mm <= TARGET_MM and r.rate_hz > 0
        assert r.n_failed == 0 and len(r.candidates) == 2
    (row,) = matched_rows(runs)
    ratio = row["ratio_tbcm_over_crm_sm"]
    assert ratio == runs[0].rate_hz / runs[1].rate_hz
    paths = write_matched(runs, tmp_path)
    rows = list(csv.DictReader(paths["csv"].open()))
    assert rows[0]["crm_sm_matched"] == "yes" and float(rows[0]["crm_sm_error_mm"]) <= TARGET_MM


def test_compare_cli_quick_exits_zero(tmp_path):
    from ccrobot.cli import main

    assert (
        main(
            [
                "compare",
                "--quick",
                "--no-figures",
                "--models",
                "tbcm,crm_sm",
                "--out",
                str(tmp_path / "c"),
            ]
        )
        == 0
    )
    assert (tmp_path / "c" / "compare_matched.md").exists()
