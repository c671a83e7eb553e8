"""``ccrobot.runtime`` imports without the hardware SDKs (runs with or without pyads)."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_runtime_does_not_import_pyads():
    code = (
        "import sys; sys.modules['pyads'] = None\n"  # pyads absent
        "import ccrobot.runtime as r\n"
        "assert 'pyads' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "v = r.AdsVariables(*'abcdefg')\n"
        "try:\n"
        "    r.AdsBackend(r.AdsConfig('127.0.0.1.1.1', v)).open()\n"
        "except ImportError as e:\n"
        "    assert 'ccrobot[hardware]' in str(e)\n"
        "else:\n"
        "    raise SystemExit('no ImportError')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_importing_the_runtime_does_not_import_viser():
    code = (
        "import sys; sys.modules['viser'] = None\n"  # viser absent
        "import ccrobot.runtime, ccrobot.runtime.view as v\n"
        "try:\n"
        "    v.LiveView(0.05)\n"
        "except ImportError as e:\n"
        "    assert 'ccrobot[viz]' in str(e)\n"
        "else:\n"
        "    raise SystemExit('no ImportError')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
