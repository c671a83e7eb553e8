"""The estimator's status codes where the docs list them (docs/perception.md's table,
docs/conventions.md's list, the enum's own docstring) are the EstimateStatus enum (kept
apart from the estimator's tests: the mutation check copies src and tests only)."""

from __future__ import annotations

import re
from pathlib import Path

from ccrobot.estimation import ESTIMATE_REASONS, EstimateStatus

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_every_copy_of_the_status_codes_is_the_enum():
    enum = {(int(s), s.name) for s in EstimateStatus}
    table = (DOCS / "perception.md").read_text()
    rows = re.findall(r"^\| (\d) \| ([A-Z_]+) \|", table, flags=re.M)
    assert {(int(c), n) for c, n in rows} == enum
    conv = (DOCS / "conventions.md").read_text()
    listed = re.search(r"EstimateStatus`[^:]*: (.*?); `valid`", conv, flags=re.S)
    pairs = re.findall(r"(\d)\s+`([A-Z_]+)`", listed.group(1))
    assert {(int(c), n) for c, n in pairs} == enum
    doc = re.findall(r"^\s+(\d)\s+([A-Z_]+)\s", EstimateStatus.__doc__, flags=re.M)
    assert {(int(c), n) for c, n in doc} == enum
    assert set(ESTIMATE_REASONS) == set(EstimateStatus)
