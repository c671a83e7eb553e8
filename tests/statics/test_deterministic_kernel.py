"""The compiled solver gives the same bits whatever numba compiled before it (docs/speed.md,
"Floating-point flags").

numba links a callee loaded from its on-disk cache as object code, but inlines a callee it
compiles in the same session: the same source then reaches LLVM in a different context. With
fast-math reassociation LLVM reordered sums differently in the two contexts, and the results
depended on which kernels came from the cache (measured: recompiling only the entry points
against cached kernels changed the bits of 1,277 of the 2,000 sets of the random working-range
batch, its iteration counts, and whether its edge set converged). The kernel keeps no
reassociation, so the two builds must agree bit for bit.

The test copies the warm cache into a scratch folder, removes the entry points' kernels from
it (``statics/_entry.py``: they are recompiled, their callees come from the cache) and
solves a batch in a fresh process there; this process solves the same batch with the kernels
it has.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ccrobot
from ccrobot import _numba_cache

SCRIPT = """
import sys
import numpy as np
import ccrobot
t = np.random.default_rng(17).uniform(0.0, 9.5, (200, 8))
res = ccrobot.Solver(ccrobot.load_robot("dual")).solve(t)
np.savez(sys.argv[1], state=res.state, iterations=res.iterations, status=res.status,
         tip_pose=res.tip_pose)
"""


@pytest.mark.slow
def test_entry_points_recompiled_against_cached_kernels_give_the_same_bits(tmp_path):
    t = np.random.default_rng(17).uniform(0.0, 9.5, (200, 8))
    here = ccrobot.Solver(ccrobot.load_robot("dual")).solve(t)  # fills the cache if cold
    base = _numba_cache.configured
    if base is None:
        pytest.skip("the numba cache is not keyed (CCROBOT_NUMBA_CACHE_KEYED=0)")
    cache = tmp_path / "cache"
    shutil.copytree(base, cache, symlinks=True)
    entry = _numba_cache.kernel_folder(cache)
    assert any(entry.glob("*.nbi")), "the entry points were not in the cache"
    shutil.rmtree(entry)
    out = tmp_path / "other.npz"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), CCROBOT_NUMBA_CACHE_PRUNE="0")
    subprocess.run(
        [sys.executable, "-c", SCRIPT, str(out)],
        env=env,
        check=True,
        timeout=1200,
        capture_output=True,
    )
    assert any(Path(entry).glob("*.nbi"))  # the entry points were compiled there
    other = np.load(out)
    np.testing.assert_array_equal(other["status"], here.status)
    np.testing.assert_array_equal(other["iterations"], here.iterations)
    np.testing.assert_array_equal(other["state"], here.state)  # bit for bit
    np.testing.assert_array_equal(other["tip_pose"], here.tip_pose)
