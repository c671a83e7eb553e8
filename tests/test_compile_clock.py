"""ccrobot.numerics.compile_clock: the CPU time a thread spends in numba's compiler, its own
only (a compile in another thread does not count), nothing outside the compiler."""

from __future__ import annotations

import threading
import time

import numba
import numpy as np

from ccrobot.numerics.compile_clock import compiler_thread_time


def _fresh_function():
    """A numba function that no process has compiled or cached (cache off)."""

    @numba.njit(cache=False)
    def f(x):
        s = 0.0
        for i in range(x.size):
            s += np.sin(x[i]) * x[i]
        return s

    return f


def test_a_compile_counts_in_its_own_thread_and_a_compiled_call_does_not():
    f = _fresh_function()
    x = np.linspace(0.0, 1.0, 5)
    c0, t0 = compiler_thread_time(), time.thread_time()
    f(x)  # compiles
    c1, t1 = compiler_thread_time(), time.thread_time()
    assert 0.0 < c1 - c0 <= t1 - t0 + 1e-3  # within the thread's CPU time of the call [s]
    assert c1 - c0 >= 0.5 * (t1 - t0)  # the call's CPU time is mostly the compile
    f(x)  # compiled: no time in the compiler
    assert compiler_thread_time() == c1
    seen = []
    other = threading.Thread(
        target=lambda: seen.append((_fresh_function()(x), compiler_thread_time()))
    )
    other.start()
    other.join()
    assert seen[0][1] > 0.0  # the other thread's compile, on its own clock
    assert compiler_thread_time() == c1  # and not on this one's
