"""The export of a 34 s probe session (34k F/T frames, every stream at 1 kHz, the tracker at
20 Hz, truth knots with 26 backbone points) stays within 10 s of CPU time (docs/interop.md).

A budget, not a benchmark: CPU time of this process (``time.process_time``), best of two,
on a machine that other work shares (a second pass only when the first is over the budget:
the best of two is within it exactly when one of them is); the figure measured is printed."""

from __future__ import annotations

import time

import numpy as np

from ccrobot.frames import Recording, Stream
from ccrobot.interop import export_mcap

BUDGET_S = 10.0


def _stretched(rec: Recording, duration_s: float) -> Recording:
    """``rec``'s streams repeated to ``duration_s`` at their own rates (real dtypes and
    shapes; the values repeat)."""
    streams = {}
    for name, s in rec.streams.items():
        dt = float(np.median(np.diff(s.time))) if s.time.size > 1 else 1.0
        if name == "truth":
            dt = 0.02  # 50 knots per second: more than the probe protocol solves
        n = int(round(duration_s / dt))
        idx = np.arange(n) % s.time.size
        streams[name] = Stream(np.arange(n) * dt, {k: a[idx] for k, a in s.data.items()})
    return Recording(rec.kind, streams, rec.meta)


def test_probe_session_of_34_s_exports_within_budget(probe_session, tmp_path):
    rec = _stretched(probe_session, 34.0)
    assert rec["ft"].time.size == 34_000 and rec["gauges"].time.size == 34_000
    best = np.inf
    for k in range(2):  # the second pass only when the first is over the budget
        t0 = time.process_time()
        summary = export_mcap(rec, tmp_path / f"probe{k}.mcap")
        best = min(best, time.process_time() - t0)
        if best <= BUDGET_S:
            break
    print(f"export of {summary.messages} messages: {best:.2f} s CPU")
    assert summary.counts["/ccrobot/ft/wrench"] == 34_000
    assert best <= BUDGET_S
