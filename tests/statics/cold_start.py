"""The statics cold start, compiled once for the two tests that need an empty numba cache
(test_compile_once.py, test_deterministic_kernel.py): one fresh process runs the demo's
solves (:data:`DEMO`), reports what they compiled, then solves a random batch in parallel
(:data:`BATCH`) and saves it; the session fixture ``cold_statics`` (conftest.py) holds the
result. A second cold process of the same solves would compile the same kernels again."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fresh_process import compiled_signatures

# the demo's solves: what test_compile_once.py checks was compiled, and nothing else
DEMO = """
import numpy as np
import ccrobot
robot = ccrobot.load_robot("dual")
ccrobot.solve(robot, np.zeros(8))
ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0})
ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0}, unloading=True)
ccrobot.Solver(robot).solve(np.full((3, 8), 0.5), parallel=False)
"""

# a random batch of the dual robot, solved in parallel, saved to sys.argv[1]
BATCH = """
import sys
import numpy as np
import ccrobot
t = np.random.default_rng(17).uniform(0.0, 9.5, (200, 8))
res = ccrobot.Solver(ccrobot.load_robot("dual")).solve(t)
np.savez(sys.argv[1], state=res.state, iterations=res.iterations, status=res.status,
         tip_pose=res.tip_pose)
"""
# the same batch solved in one thread: the solve entry point alone (statics/_entry.py
# solve_range), which a parallel solve runs on chunks of the batch in several threads
# (statics/_parallel.py: the same compiled function, nothing else compiled)
BATCH_SERIAL = BATCH.replace(".solve(t)", ".solve(t, parallel=False)")
assert BATCH_SERIAL != BATCH


@dataclass(frozen=True)
class ColdStart:
    """What the cold process left: the signatures the demo's solves compiled, its numba
    cache (every kernel of both compiled in that one session) and the saved batch."""

    signatures: dict[str, list[str]]
    cache: Path
    batch: Path


def run_cold_start(folder: Path, timeout_s: float = 1800) -> ColdStart:
    cache, batch = folder / "cache", folder / "first.npz"
    # pruning off: the cache's folders must stay for the second process that reuses them
    sigs = compiled_signatures(
        DEMO,
        cache,
        timeout_s,
        after=BATCH,
        args=(str(batch),),
        env={"CCROBOT_NUMBA_CACHE_PRUNE": "0"},
    )
    return ColdStart(sigs, cache, batch)
