"""Fixtures of the bench tests: one quick simulated session (as in ``tests/twin``)."""

from __future__ import annotations

import pytest

from ccrobot.twin.protocols import run_protocol


@pytest.fixture(scope="session")
def quick_session(pytestconfig):
    """Quick A-0g session (4 truth knots per stroke), seed 3, with sensor noise; simulated
    once per test run and shared through a file (tests/shared_sessions.py) by tests/twin and
    tests/bench."""
    from shared_sessions import shared_recording

    return shared_recording(
        pytestconfig, "A-0g-seed3-quick", lambda: run_protocol("A-0g", seed=3, quick=True)
    )
