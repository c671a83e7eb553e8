"""The compiled solver gives the same bits whatever numba compiled before it (docs/speed.md,
"Floating-point flags").

numba links a callee loaded from its on-disk cache as object code, but inlines a callee it
compiles in the same session: the same source then reaches LLVM in a different context. With
fast-math reassociation LLVM reordered sums differently in the two contexts, and the results
depended on which kernels came from the cache (measured: recompiling only the entry points
against cached kernels changed the bits of 1,277 of the 2,000 sets of the random working-range
batch and some of its iteration counts). The kernel keeps no
reassociation, so the two builds must agree bit for bit.

The test compiles every kernel in a fresh process with an empty cache and solves a batch
there in parallel (the process of the ``cold_statics`` fixture, statics/cold_start.py, which
first runs the demo's solves for test_compile_once.py; everything compiled in that one
session); then it removes the entry points' kernels from that cache (``statics/_entry.py``)
and solves the batch again in a second fresh process, in one thread: the solve entry point
``solve_range`` is recompiled there with its callees linked from the cache. A parallel solve
runs that same compiled function on chunks of the batch in several threads
(statics/_parallel.py), so the one-thread solve compares the same kernel code in the other
build.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccrobot import _numba_cache
from statics.cold_start import BATCH_SERIAL


@pytest.mark.slow
def test_entry_points_recompiled_against_cached_kernels_give_the_same_bits(tmp_path, cold_statics):
    if _numba_cache.configured is None:
        pytest.skip("the numba cache is not keyed (CCROBOT_NUMBA_CACHE_KEYED=0)")
    # the fixture's cache is this test's alone from here on: the entry points leave it
    cache = cold_statics.cache
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), CCROBOT_NUMBA_CACHE_PRUNE="0")

    def solve_in_fresh_process(name):
        out = tmp_path / name
        subprocess.run(
            [sys.executable, "-c", BATCH_SERIAL, str(out)],
            env=env,
            check=True,
            timeout=1800,
            capture_output=True,
        )
        return np.load(out)

    first = np.load(cold_statics.batch)  # everything compiled in one session
    entry = _numba_cache.kernel_folder(cache)
    assert any(entry.glob("*.nbi")), "the entry points were not cached"
    shutil.rmtree(entry)
    other = solve_in_fresh_process("other.npz")  # solve_range against the cached kernels
    assert any(Path(entry).glob("*.nbi"))  # the entry points were compiled again
    for name in ("status", "iterations", "state", "tip_pose"):
        np.testing.assert_array_equal(other[name], first[name], err_msg=name)  # bit for bit
