"""A parallel batch runs the serial path's compiled range on chunks over threads
(statics/_parallel.py): every thread count and chunking gives the serial solve's bits, each
element solved once."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import ccrobot
from ccrobot.statics import _parallel
from statics.cases import assert_results_equal


@pytest.mark.parametrize("threads", sorted({1, 2, numba.config.NUMBA_NUM_THREADS}))
@pytest.mark.parametrize("B", [2, 9, 37])
def test_every_thread_count_gives_the_serial_bits(dual, threads, B):
    """B = 2: two one-element chunks; 9 and 37: more chunks than threads, chunks of
    unequal size (37 over 8 x threads), the last chunk included."""
    rng = np.random.default_rng(B)
    t = rng.uniform(0.0, 6.0, (B, 8))
    unloading = rng.random(B) < 0.5
    solver = ccrobot.Solver(dual)
    ser = solver.solve(t, unloading=unloading, parallel=False)
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        par = solver.solve(t, unloading=unloading, parallel=True)
    finally:
        numba.set_num_threads(before)
    assert_results_equal(par, ser)


def test_each_chunk_is_solved_once_on_its_own_range(monkeypatch):
    """The ranges given to the compiled solve tile 0 .. B exactly (no element twice, none
    left out), in min(B, 8 x threads) chunks, on at most that many threads."""
    calls = []
    monkeypatch.setattr(_parallel, "solve_range", lambda lo, hi, *a: calls.append((lo, hi)))
    monkeypatch.setattr(_parallel.numba, "get_num_threads", lambda: 3)
    for B in (2, 5, 24, 25, 101):
        calls.clear()
        _parallel.solve_parallel(None, None, None, None, None, np.empty((B, 2)))
        ranges = sorted(calls)
        assert len(ranges) == min(B, 24), B
        assert ranges[0][0] == 0 and ranges[-1][1] == B
        assert all(a[1] == b[0] for a, b in zip(ranges[:-1], ranges[1:], strict=True)), ranges
        assert all(hi > lo for lo, hi in ranges), ranges


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("failing", [0, 12])
def test_an_error_in_a_chunk_reaches_the_caller(monkeypatch, failing, threads):
    """A chunk that raises (in this thread, the only one with threads = 1, or a helper)
    raises from the solve; every other chunk has returned by then."""
    done = []

    def solve_range(lo, hi, *args):
        if lo == failing:
            raise MemoryError(f"chunk at {lo}")
        done.append(lo)

    monkeypatch.setattr(_parallel, "solve_range", solve_range)
    monkeypatch.setattr(_parallel.numba, "get_num_threads", lambda: threads)
    with pytest.raises(MemoryError, match=f"chunk at {failing}"):
        _parallel.solve_parallel(None, None, None, None, None, np.empty((16, 2)))
    assert failing not in done and len(done) <= 15
