"""``ccrobot bench ...`` from the command line (smoke tests: a benchmark is not a timed unit
test)."""

from __future__ import annotations

import time

from ccrobot.cli import main


def test_bench_speed_quick_runs(capsys):
    """Smoke test only (a benchmark is not a timed unit test); about 2 s on the 2-core
    development machine, so not marked slow."""
    start = time.perf_counter()
    assert main(["bench", "speed", "--quick", "--robot", "single-linear"]) == 0
    out = capsys.readouterr().out
    assert "single-linear" in out and "machine:" in out
    # one-thread rows in CPU time, the machine's CPU model and load named
    assert "load average" in out and "one thread: CPU time" in out
    assert "| warm single solve on dual-linear" in out and "per map, one thread [us]" in out
    assert time.perf_counter() - start < 120  # [s] generous: a shared 2-core machine
