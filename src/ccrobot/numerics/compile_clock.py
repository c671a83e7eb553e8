"""CPU time a thread spent in numba's compiler: what a time budget leaves out.

A call that reaches a compiled function not yet compiled in the process compiles it (seconds
of CPU) or loads it from numba's on-disk cache (milliseconds), so the CPU time of the first
such call depends on what the process compiled before, not on the work asked of it. A time
budget that counted that time would judge the same work differently in a process that
compiled its kernels and in one that loaded them.

numba holds its global compiler lock for every compile and every cache load and announces
each acquisition with a ``"numba:compiler_lock"`` event (numba's event API,
``numba.core.event``). A listener registered here adds up, per thread, the thread's CPU time
(``time.thread_time``) from its first acquisition to its last release of the (reentrant) lock.
A thread waiting for another's compile spends no CPU time on the wait.
"""

from __future__ import annotations

import threading
import time

from numba.core import event

__all__ = ["compiler_thread_time"]


class _CompilerClock(event.Listener):
    """Adds up each thread's CPU time inside numba's compiler lock."""

    def __init__(self) -> None:
        self.local = threading.local()

    def on_start(self, ev) -> None:
        s = self.local
        depth = getattr(s, "depth", 0)
        if depth == 0:
            s.since = time.thread_time()
        s.depth = depth + 1

    def on_end(self, ev) -> None:
        s = self.local
        depth = getattr(s, "depth", 0)
        if depth == 0:  # the lock was taken before this listener was registered
            return
        s.depth = depth - 1
        if depth == 1:
            s.total = getattr(s, "total", 0.0) + (time.thread_time() - s.since)


_CLOCK = _CompilerClock()
event.register("numba:compiler_lock", _CLOCK)


def compiler_thread_time() -> float:
    """The calling thread's CPU time spent in numba's compiler (compiling or loading compiled
    functions from the cache) since this module was imported [s], the compile in progress
    included. Subtract its change over an interval from ``time.thread_time()``'s to get the
    interval's CPU time outside the compiler."""
    s = _CLOCK.local
    total = getattr(s, "total", 0.0)
    if getattr(s, "depth", 0):
        total += time.thread_time() - s.since
    return total
