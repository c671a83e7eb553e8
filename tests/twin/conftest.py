"""Shared fixtures of the simulated-bench tests: one quick session, simulated once, and the
small seeded calibration-rig sessions (the same as ``tests/sensing``'s fixtures)."""

from __future__ import annotations

import pytest

from ccrobot.twin.bracket import make_drive_unit
from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol
from ccrobot.twin.protocols import run_protocol

SMALL_PROTOCOL = ProtocolParams(n_sessions=5, duration=30.0, sample_rate=200.0)


@pytest.fixture(scope="session")
def quick_session(pytestconfig):
    """Quick A-0g session (4 truth knots per stroke), seed 3, with sensor noise; simulated
    once per test run and shared through a file (tests/shared_sessions.py) by tests/twin and
    tests/bench."""
    from shared_sessions import shared_recording

    return shared_recording(
        pytestconfig, "A-0g-seed3-quick", lambda: run_protocol("A-0g", seed=3, quick=True)
    )


@pytest.fixture(scope="session")
def small_protocol():
    return SMALL_PROTOCOL


@pytest.fixture(scope="session")
def unit():
    return make_drive_unit(seed=0)


@pytest.fixture(scope="session")
def small_sessions(unit):
    return simulate_protocol(unit, SMALL_PROTOCOL, seed=0)
