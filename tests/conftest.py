"""Shared fixtures: the preset robots, loaded once per test session.

``ccrobot.solve`` keeps its Solvers in a cache keyed on the robot's value
(``ccrobot.statics.solver_for``), so equal robots share the flattened arrays either way.
"""

from __future__ import annotations

import pytest

import ccrobot
import ccrobot.cli


@pytest.fixture(autouse=True)
def _no_first_run_notice(monkeypatch):
    """The CLI's first-run notice depends on whether this source's kernels are cached yet,
    which changes during a test session; tests of CLI output see no notice
    (tests/cli/test_progress_cli.py tests it on its own)."""
    monkeypatch.setattr(ccrobot.cli, "_kernels_cold", lambda: False)


@pytest.fixture(scope="session")
def single():
    """Segment A only, superelastic (preset ``single``)."""
    return ccrobot.load_robot("single")


@pytest.fixture(scope="session")
def single_linear():
    """Segment A only, linear elastic, literal Table 1 values (preset ``single-linear``)."""
    return ccrobot.load_robot("single-linear")


@pytest.fixture(scope="session")
def dual():
    """Segments A + B, superelastic (preset ``dual``)."""
    return ccrobot.load_robot("dual")


@pytest.fixture(scope="session")
def dual_linear():
    """Segments A + B, linear elastic (preset ``dual-linear``)."""
    return ccrobot.load_robot("dual-linear")
