"""Counts are bounded before anything is allocated, and options that cannot apply are
refused, not ignored: each a one-line error with exit 2, quickly (no run starts)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ccrobot import load_robot
from ccrobot.bench.sweep import MAX_POINTS, spec_from_dict
from ccrobot.cli import EXIT_USAGE, main
from ccrobot.runtime.session import RunOptions
from ccrobot.statics import Solver
from ccrobot.twin.calibration_rig import ProtocolParams


@pytest.mark.parametrize(
    "argv, match",
    [
        (["calibrate", "simulate", "-o", "{tmp}/s", "--sessions", "1000000000"],
         "n_sessions = 1000000000: must be at most 10000"),
        (["calibrate", "simulate", "-o", "{tmp}/s", "--rate-Hz", "1e300"],
         "sample_rate = 1e+300 Hz: must be at most 100000 Hz"),
        (["calibrate", "simulate", "-o", "{tmp}/s", "--duration-s", "1e12"],
         "samples per session: must be at most 1e+08"),
        (["compare", "--out", "{tmp}/c", "--steps", "1000000000000"],
         "steps = 1000000000000: must be an integer in [1, 10000]"),
        (["compare", "--out", "{tmp}/c", "--cases", ""], "--cases '': names nothing"),
        (["compare", "--out", "{tmp}/c", "--models", " , "], "--models ' , ': names nothing"),
        (["experiment", "table2", "--out", "{tmp}/t", "--cases", ""], "--cases '': names nothing"),
        (["experiment", "table2", "--out", "{tmp}/t", "--models", ""],
         "--models '': names nothing"),
        (["identify", "{tmp}/none.h5", "-o", "{tmp}/r.toml", "--report", "{tmp}/r", "--params", ""],
         "--params '': names nothing"),
        (["run", "--backend", "sim", "--view-port", "-1"],
         "view_port = -1: must be a port in [1, 65535]"),
        (["run", "--backend", "sim", "--view-port", "70000"], "view_port = 70000"),
        (["run", "--backend", "sim", "--rt-priority", "500"],
         "rt_priority = 500: must be 0 (off) or a SCHED_FIFO priority in [1, 99]"),
        (["run", "--backend", "sim", "--rt-priority", "-3"], "rt_priority = -3"),
        (["run", "--backend", "sim", "--speed", "2"], "only the replay backend has a speed"),
        (["run", "--backend", "sim", "--duration-s", "1e300"],
         "duration_s = 1e+300: must be in (0, 604800] s"),
    ],
)  # fmt: skip
def test_unbounded_or_inapplicable_options_are_refused_at_once(tmp_path, capsys, argv, match):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    t0 = time.process_time()
    assert main(argv) == EXIT_USAGE
    assert time.process_time() - t0 < 30  # CPU s: refused before any run (a run is minutes)
    err = capsys.readouterr().err
    assert match in err and len(err.splitlines()) == 1, err
    assert "Traceback" not in err


def test_a_huge_sweep_grid_is_counted_not_built():
    keys = {f"segment.A.beam_depth_mm{i}": list(np.linspace(0.2, 0.25, 10)) for i in range(12)}
    t0 = time.process_time()
    with pytest.raises(
        ValueError, match=rf"the grid has 1000000000000 points: at most {MAX_POINTS}"
    ):
        spec_from_dict({"sample": "grid", "keys": keys})
    assert time.process_time() - t0 < 5  # CPU s: 10^12 dicts would never finish


def test_library_bounds():
    with pytest.raises(ValueError, match=r"max_iter = 1000000000000000000000000000000: must be"):
        Solver(load_robot("single-linear"), max_iter=10**30)
    with pytest.raises(ValueError, match="n_sessions"):
        ProtocolParams(n_sessions=10**9)
    with pytest.raises(ValueError, match="view_port = True"):
        RunOptions(view_port=True)
    RunOptions(backend="replay", replay_file="x.h5", speed=2.0)  # where a speed applies
