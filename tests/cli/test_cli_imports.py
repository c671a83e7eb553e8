"""What the command line imports before a command runs: every ``ccrobot`` process builds the
whole parser, so a module the parser imports costs every command (and ``--help``) its import
time. The calibration fit's scipy.linalg (with numpy.f2py: 0.7-1.0 s of CPU per process at
load 12 on the 2-core machine) is imported by the fit only (``ccrobot.sensing`` loads
``ccrobot.sensing.fitting`` on first use of its names)."""

from __future__ import annotations

import subprocess
import sys


def test_the_parser_imports_no_fitting_code_and_the_fit_names_still_resolve():
    code = (
        "import sys\n"
        "from ccrobot.cli import build_parser\n"
        "build_parser().parse_args(['calibrate', 'fit', 'x', '-o', 'y'])\n"
        "heavy = [m for m in ('scipy.linalg', 'ccrobot.sensing.fitting') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "import ccrobot.sensing as s\n"
        "from ccrobot.sensing import FitOptions, fit_calibration\n"
        "from ccrobot.sensing.fitting import score_sessions\n"
        "assert s.score_sessions is score_sessions and s.FitResult.__name__ == 'FitResult'\n"
        "assert FitOptions.__module__ == fit_calibration.__module__ == 'ccrobot.sensing.fitting'\n"
        "try:\n"
        "    s.no_such_name\n"
        "except AttributeError as e:\n"
        "    assert 'no_such_name' in str(e)\n"
        "else:\n"
        "    raise SystemExit('no AttributeError')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
