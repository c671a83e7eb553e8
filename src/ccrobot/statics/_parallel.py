"""A batch solved on several threads: each thread runs the compiled batch range
(:func:`ccrobot.statics._entry.solve_range`, compiled with ``nogil``: it releases the GIL) on
contiguous chunks of the batch, which it takes in turn, so the serial and the parallel solve
run the same machine code.

Why threads of Python and not numba's ``prange``: numba compiles every function as a module of
its own, with all its callees linked in, and optimises and emits the machine code of the whole
module; a ``parallel=True`` wrapper that only called ``solve_range`` on chunks recompiled the
whole solver below it that way (10.8 s of CPU, a third of a fresh process's compile of the
demo's solves and a parallel batch; docs/speed.md, "Cold start"). The chunks are the ones the
wrapper had: ``min(B, 8 * numba.get_num_threads())`` of them (``numba.set_num_threads`` still
sets how many threads a batch uses).
"""

from __future__ import annotations

import itertools
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numba

from ccrobot.statics._entry import solve_range

__all__ = ["solve_parallel"]

_lock = threading.Lock()
#: (process id, workers, executor) of the pool the last batch used, or None.
_pool: tuple[int, int, ThreadPoolExecutor] | None = None


def _executor(workers: int) -> ThreadPoolExecutor:
    """A thread pool of at least ``workers`` threads, made once per process (a forked child
    has none of its parent's threads: it makes its own)."""
    global _pool
    with _lock:
        if _pool is None or _pool[0] != os.getpid() or _pool[1] < workers:
            if _pool is not None and _pool[0] == os.getpid():
                _pool[2].shutdown(wait=False)
            _pool = (
                os.getpid(),
                workers,
                ThreadPoolExecutor(workers, thread_name_prefix="ccrobot-solve"),
            )
        return _pool[2]


def solve_parallel(fin, fmodel, imodel, opts, fout, iout) -> None:
    """Solve every element of a batch (the buffers of ``solve_range``) in
    ``min(B, 8 * numba.get_num_threads())`` contiguous chunks, on up to
    ``numba.get_num_threads()`` threads, this one included."""
    B = iout.shape[0]
    threads = numba.get_num_threads()
    n_chunks = min(B, 8 * threads)
    bounds = [c * B // n_chunks for c in range(n_chunks + 1)]
    chunks = itertools.count()  # (its next() holds the GIL: each chunk is taken once)
    stop = threading.Event()  # set when this thread's part failed: the helpers take no more

    def work() -> None:
        for c in chunks:
            if c >= n_chunks or stop.is_set():
                return
            solve_range(bounds[c], bounds[c + 1], fin, fmodel, imodel, opts, fout, iout)

    futures = []
    for _ in range(min(threads, n_chunks) - 1):
        try:
            futures.append(_executor(threads - 1).submit(work))
        except RuntimeError:  # no new threads once the interpreter shuts down: this one
            break
    try:
        work()
    except BaseException:
        stop.set()
        raise
    finally:
        for f in futures:
            f.result()
