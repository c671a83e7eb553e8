"""A 1 kHz loop for the worker tests, paced by a 1 ms sleep per frame: at least ``n``
frames, and on until the test's event has happened (e.g. the tenth result of a child), so
that a busy machine, on which a child at niceness 10 beside other jobs makes fewer updates
per second, makes the loop longer instead of failing the test; a generous wall cap fails it
with what was missing. What a test asserts of the loop's own step is timed inside ``step``
alone: the pacing sleep overruns by milliseconds on a busy machine, a wait for the worker
would be in the step."""

from __future__ import annotations

import time

#: The wall cap of one paced loop, s (an idle machine needs well under one).
WALL_CAP_S = 60.0


def paced_loop(step, n: int, until=None, what: str = "the event", cap_s: float = WALL_CAP_S):
    """``step(k)`` for k = 0, 1, ..., a 1 ms sleep after each, ``n`` times at least and
    until ``until(results)`` holds (None: ``n`` times). Returns (the results, the mean wall
    time of one ``step`` call, s). Fails when ``cap_s`` of wall time pass first."""
    out = []
    inside = 0.0
    deadline = time.monotonic() + cap_s
    while len(out) < n or (until is not None and not until(out)):
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not reached in {cap_s:.0f} s ({len(out)} frames)")
        t0 = time.perf_counter()
        out.append(step(len(out)))
        inside += time.perf_counter() - t0
        time.sleep(0.001)
    return out, inside / len(out)
