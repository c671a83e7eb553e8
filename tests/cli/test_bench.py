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


def test_bench_estimate_reports_both_paths(capsys):
    """Smoke test of ``ccrobot bench estimate`` (20 updates, one run): the machine and its
    load, CPU and wall figures of the bounded update and of the former path beside it, the
    re-acquisition share, the force-only path; bad counts are usage errors."""
    from ccrobot.cli import EXIT_USAGE

    argv = ["bench", "estimate", "--method", "weighted", "--frames", "20", "--repeats", "1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "machine:" in out and "load average after:" in out
    assert "updates/s on one core (CPU time;" in out and "ms wall" in out
    assert "former path" in out and "bounded / former, same process" in out
    assert "re-acquisition in" in out and "force-only path p50 / p99" in out
    assert "tracking updates p50 / p99 / max" in out and "re-acquiring updates " in out
    assert main(["bench", "estimate", "--frames", "5"]) == EXIT_USAGE
    assert main(["bench", "estimate", "--repeats", "0"]) == EXIT_USAGE


def test_bench_estimate_splits_tracking_from_reacquiring_updates():
    """The percentiles of the two kinds of update apart: each kind's own numbers, NaN for a
    kind without an update."""
    import math

    import numpy as np

    from ccrobot.bench.estimate_rate import split_percentiles

    cpu = np.array([0.5, 2.0, 0.7, 3.0, 0.6, 2.5])  # ms
    searched = np.array([False, True, False, True, False, True])
    got = split_percentiles(cpu, searched)
    assert got["tracking_p50_ms"] == 0.6 and got["tracking_max_ms"] == 0.7
    assert got["search_p50_ms"] == 2.5 and got["search_max_ms"] == 3.0
    assert got["tracking_p99_ms"] == np.percentile([0.5, 0.7, 0.6], 99)
    assert got["search_p99_ms"] == np.percentile([2.0, 3.0, 2.5], 99)
    none = split_percentiles(cpu[~searched], searched[~searched])
    assert none["tracking_p50_ms"] == 0.6 and math.isnan(none["search_p99_ms"])
