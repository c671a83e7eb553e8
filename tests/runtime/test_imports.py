"""``ccrobot.runtime`` imports without the hardware SDKs (runs with or without pyads) and
without viser, and its modules only as their names are used (the contact estimator's child
process starts on ``ccrobot.runtime.contact_worker`` alone). One child process with both
hidden checks both (its start and ccrobot's imports once); each test reads its own part of
the child's report."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

CHILD = """
import json, sys
sys.modules['pyads'] = None  # pyads absent
sys.modules['viser'] = None  # viser absent
report = {}
import ccrobot.runtime.contact_worker  # the contact estimator's child process starts so
report['worker_start'] = sorted(m for m in sys.modules if m.startswith('ccrobot.runtime.'))
import ccrobot.runtime as r
report['pyads_loaded'] = 'pyads' in [m for m in sys.modules if sys.modules[m] is not None]
import ccrobot.runtime.view as v
for name, make in (
    ('ads', lambda: r.AdsBackend(r.AdsConfig('127.0.0.1.1.1', r.AdsVariables(*'abcdefg'))).open()),
    ('view', lambda: v.LiveView(0.05)),
):
    try:
        make()
    except ImportError as e:
        report[name] = str(e)
    else:
        report[name] = None
print(json.dumps(report))
"""


@pytest.fixture(scope="module")
def child_report():
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.splitlines()[-1])


def test_importing_the_runtime_does_not_import_pyads(child_report):
    assert child_report["pyads_loaded"] is False
    assert child_report["ads"] is not None, "no ImportError"
    assert "ccrobot[hardware]" in child_report["ads"]


def test_importing_the_runtime_does_not_import_viser(child_report):
    assert child_report["view"] is not None, "no ImportError"
    assert "ccrobot[viz]" in child_report["view"]


def test_the_contact_workers_start_imports_no_other_runtime_module(child_report):
    """``python -m ccrobot.runtime.contact_worker`` imports the package first: its names are
    imported from their modules on first use, so the child imports no loop, log or sim."""
    assert child_report["worker_start"] == ["ccrobot.runtime.contact_worker"]
