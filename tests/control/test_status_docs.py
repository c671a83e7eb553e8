"""The status table of docs/control.md is the InverseStatus enum (kept apart from the
inverse's tests: the mutation check copies src and tests only)."""

from __future__ import annotations

import re
from pathlib import Path

from ccrobot.control import INVERSE_REASONS, InverseStatus


def test_the_status_table_of_the_docs_is_the_enum():
    """docs/control.md lists every InverseStatus with its code, and nothing else; every status
    has a reason."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "control.md").read_text()
    rows = re.findall(r"^\| (\d) \| ([A-Z_]+) \|", text, flags=re.M)
    assert {(int(c), n) for c, n in rows} == {(int(s), s.name) for s in InverseStatus}
    assert set(INVERSE_REASONS) == set(InverseStatus)
