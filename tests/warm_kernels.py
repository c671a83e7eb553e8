"""Compile the kernels that most of the test suite needs before its workers start (`make test`).

Without this step both pytest-xdist workers start cold and, where their first tests need the
same kernels, compile them at the same moment: the statics solve path alone is ~34 s CPU
(~15 s more for its parallel entry point) on the 2-core machine, paid twice. Here the jobs
below run in ``--jobs`` fresh processes, largest first, each taking the next job when it is
free, and write the compiled code into ``NUMBA_CACHE_DIR``; the workers then load it from the
cache (numba writes each cache file under a temporary name and renames it, so concurrent
writers and readers are safe: see numba.core.caching).

Each job calls the public API as the tests do, with the same argument types, so it compiles
the same signatures; a kernel that no job covers is compiled by the first test that needs it,
as without this step. Nothing here asserts: a failing job prints one line and the tests report
the error. Run: ``python tests/warm_kernels.py --jobs 2``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor


def statics_solve() -> None:
    """The demo's solves: one case, unloading, a serial batch (the serial entry point)."""
    import numpy as np

    import ccrobot

    robot = ccrobot.load_robot("dual")
    ccrobot.solve(robot, np.zeros(8))
    ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0}, unloading=True)
    ccrobot.Solver(robot).solve(np.full((3, 8), 0.5), parallel=False)


def statics_parallel() -> None:
    """A batch large enough for the parallel entry point."""
    import numpy as np

    import ccrobot

    ccrobot.Solver(ccrobot.load_robot("dual")).solve(np.full((300, 8), 0.5))


def rod_baseline() -> None:
    """A rod case that closes notches: every phase of the rod kernel (rims on)."""
    import ccrobot
    from ccrobot.baselines.rod import solve_rod

    solve_rod(ccrobot.load_robot("single"), {"C1": 20.0})


#: job name -> function, largest compile first
JOBS = {
    "rod baseline": rod_baseline,
    "statics solve": statics_solve,
    "statics parallel": statics_parallel,
}


def _run(name: str) -> tuple[str, float, str]:
    t0 = time.process_time()
    try:
        JOBS[name]()
        error = ""
    except Exception as exc:  # the tests report it; this step only warms the cache
        error = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
    return name, time.process_time() - t0, error


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    if not os.environ.get("NUMBA_CACHE_DIR"):
        print("warm_kernels: NUMBA_CACHE_DIR is not set; nothing to warm", file=sys.stderr)
        return 0
    t0 = time.monotonic()
    context = multiprocessing.get_context("spawn")  # fresh processes, as the workers are
    with ProcessPoolExecutor(max(1, args.jobs), mp_context=context) as pool:
        for name, cpu, error in pool.map(_run, JOBS):
            note = f" (failed: {error}; the tests will compile it)" if error else ""
            print(f"warm_kernels: {name}: {cpu:.1f} s CPU{note}", flush=True)
    print(f"warm_kernels: {time.monotonic() - t0:.1f} s wall", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
