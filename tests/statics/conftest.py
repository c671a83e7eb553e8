"""The statics cold start, compiled once per worker that runs the cold-start tests (they
share one xdist group, tests/conftest.py)."""

from __future__ import annotations

import pytest

from statics.cold_start import ColdStart, run_cold_start


@pytest.fixture(scope="session")
def cold_statics(tmp_path_factory) -> ColdStart:
    return run_cold_start(tmp_path_factory.mktemp("cold_statics"))
