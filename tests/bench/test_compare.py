"""The model comparison (``ccrobot.bench.compare``): its cases and its tables."""

from __future__ import annotations

import csv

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
    assert (tmp_path / "compare_pairs.csv").exists()
