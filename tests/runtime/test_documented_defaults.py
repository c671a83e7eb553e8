"""The defaults docs/runtime.md states, pinned (a changed default must change the docs)."""

from __future__ import annotations

import inspect

from ccrobot.runtime import contact_worker, estimate, log, loop, session, sim, view


def default(fn, name):
    return inspect.signature(fn).parameters[name].default


def test_documented_defaults():
    assert sim.SimBackend.BLOCK == 32  # sensor samples per batch
    assert default(loop.run_loop, "gc_period_s") == 1.0  # s
    assert loop.STAGES == ("read", "watchdog", "tensions", "estimate", "publish", "log")
    assert default(log.SessionLog, "flush_period_s") == 0.25  # s
    assert default(log.SessionLog, "n_buffers") == 3
    assert default(estimate.ContactFromTensions, "max_age_s") == 0.050  # s
    assert default(estimate.ContactFromTensions, "worker") is None  # inline
    assert contact_worker.NICE == 10
    assert session.REPLAY_CONTACT_EVERY == 4  # a replay's contact estimates: every 4th
    assert default(view.LiveView, "max_rate_hz") == 30.0
    assert default(view.LiveView, "arrow_m_per_N") == 0.02  # m per N
    assert default(estimate.ShapeFromTensions, "max_iter") == 60
    assert default(estimate.ShapeFromTensions, "tol") == 1e-8
