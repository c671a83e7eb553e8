"""Small seeded data for the sensing tests: short, low-rate sessions (the full 9-session,
1 kHz protocol is for the CLI and the README, not for unit tests)."""

from __future__ import annotations

import pytest

from ccrobot.sensing.fitting import FitOptions, fit_calibration
from ccrobot.twin.bracket import make_drive_unit
from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol

SMALL_PROTOCOL = ProtocolParams(n_sessions=5, duration=30.0, sample_rate=200.0)
SMALL_FIT = FitOptions(hidden_layer_sizes=(12, 12), max_iter=150, decimation=2)


@pytest.fixture(scope="session")
def small_protocol():
    return SMALL_PROTOCOL


@pytest.fixture(scope="session")
def small_fit_options():
    return SMALL_FIT


@pytest.fixture(scope="session")
def unit():
    return make_drive_unit(seed=0)


@pytest.fixture(scope="session")
def small_sessions(unit):
    return simulate_protocol(unit, SMALL_PROTOCOL, seed=0)


@pytest.fixture(scope="session")
def small_fit(small_sessions):
    return fit_calibration(small_sessions, SMALL_FIT)
