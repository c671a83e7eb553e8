"""Fixtures of the bench tests: one quick simulated session (as in ``tests/twin``)."""

from __future__ import annotations

import pytest

from ccrobot.twin.protocols import run_protocol


@pytest.fixture(scope="session")
def quick_session():
    """Quick A-0g session (4 truth knots per stroke), seed 3, with sensor noise."""
    return run_protocol("A-0g", seed=3, quick=True)
