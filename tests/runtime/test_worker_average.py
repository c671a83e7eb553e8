"""A contact estimator on a worker (thread or child process) averages the readings it did
not take: those dropped while it was busy, and those the loop did not estimate, go with the
next frame it takes, to the estimator's ``observe`` before its ``update``
(``ContactFromTensions(average=True)``, the default); ``average=False`` takes the newest
frame alone. A fake estimator reports which frames each update averaged, so that the test
checks the bookkeeping exactly: every reading is averaged by exactly one update, in order,
none twice, at most ``WORKER_AVERAGE_MAX`` of them."""

from __future__ import annotations

import threading
import time as _time

import numpy as np
import pytest

from ccrobot.frames import Frame
from ccrobot.runtime.backend import Reading
from ccrobot.runtime.contact_stage import WORKER_AVERAGE_MAX, ContactFromTensions
from runtime.paced import WALL_CAP_S, paced_loop
from runtime.worker_fakes import CountingFake, SlowCountingFake

TENSION = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])


def _reading(t: float) -> Reading:
    fr = Frame(t, {"ft": t}, gauge_counts=np.full(8, 1000.0), wrench=np.zeros(6))
    return Reading(fr, 0.0, {"gauges": 1, "ft": 1})


def _wait(pred, timeout=10.0):
    t0 = _time.monotonic()
    while not pred() and _time.monotonic() - t0 < timeout:
        _time.sleep(0.001)
    return pred()


@pytest.mark.parametrize("average", [True, False])
def test_the_thread_worker_averages_the_frames_it_dropped(average):
    """Frame 0 is taken and held in update; frames 1-3 arrive meanwhile: 1 and 2 are
    replaced (skipped) and, averaging, go to observe before frame 3's update."""
    gate = threading.Event()
    fake = CountingFake(gate=gate)
    stage = ContactFromTensions(fake, worker="thread", max_age_s=5.0, average=average)
    try:
        stage.step(0.000, TENSION, _reading(0.000))
        assert _wait(lambda: stage._pending is None)  # the worker holds frame 0
        for k in (1, 2, 3):
            stage.step(k * 1e-3, TENSION, _reading(k * 1e-3))
        gate.set()
        assert _wait(lambda: len(fake.blocks) == 2)
        assert stage.skipped == 2
        if average:
            assert fake.blocks == [[0.0], [1e-3, 2e-3, 3e-3]] and stage.observed == 2
        else:
            assert fake.blocks == [[0.0], [3e-3]] and stage.observed == 0
    finally:
        stage.close()


def test_the_thread_worker_averages_the_readings_the_loop_did_not_estimate():
    """``observe`` (the loop's decimation, or a loop behind) queues the reading for the
    worker's next update; ``reset`` empties the queue."""
    fake = CountingFake()
    stage = ContactFromTensions(fake, worker="thread", max_age_s=5.0)
    try:
        stage.observe(0.001, TENSION, _reading(0.001))
        stage.observe(0.002, TENSION, _reading(0.002))
        stage.step(0.003, TENSION, _reading(0.003))
        assert _wait(lambda: len(fake.blocks) == 1)
        assert fake.blocks == [[1e-3, 2e-3, 3e-3]]
        stage.observe(0.004, TENSION, _reading(0.004))
        stage.reset()
        stage.step(0.005, TENSION, _reading(0.005))
        assert _wait(lambda: len(fake.blocks) == 2)
        assert fake.blocks[1] == [5e-3]
    finally:
        stage.close()


def test_the_worker_averages_at_most_its_cap_the_newest():
    gate = threading.Event()
    fake = CountingFake(gate=gate)
    stage = ContactFromTensions(fake, worker="thread", max_age_s=5.0)
    assert WORKER_AVERAGE_MAX == 32  # readings (docs/runtime.md: 32 ms at 1 kHz)
    n = WORKER_AVERAGE_MAX + 10
    try:
        stage.step(0.0, TENSION, _reading(0.0))
        assert _wait(lambda: stage._pending is None)
        for k in range(1, n + 2):
            stage.step(k * 1e-3, TENSION, _reading(k * 1e-3))
        gate.set()
        assert _wait(lambda: len(fake.blocks) == 2)
        want = [k * 1e-3 for k in range(n - WORKER_AVERAGE_MAX + 1, n + 2)]
        assert fake.blocks[1] == want  # the cap's newest and the frame itself
    finally:
        stage.close()


def _run(stage, t0: float, n: int = 200) -> tuple[np.ndarray, int]:
    """``n`` frames 1 ms apart from ``t0`` s (more where a busy machine gave the child fewer
    than 10 updates in them: on until its tenth), then one more after the last update ended:
    (count, first, last) [1, ms, ms] of each fresh result made from these frames, and the
    number of frames before that last one."""
    got = []

    def step(k):
        e = stage.step(t0 + k * 1e-3, TENSION, _reading(t0 + k * 1e-3))
        if e.fresh and e.valid:
            got.append(np.rint(e.contact_force).astype(int))

    mine = 1e3 * t0 - 0.5  # ms: a result of these frames (not of an earlier run's)
    frames, _ = paced_loop(step, n, lambda _: sum(g[1] >= mine for g in got) >= 10,
                           "10 child updates")  # fmt: skip
    n = len(frames)
    pw = stage.estimator  # the last update ends (4 ms); the next step collects its result
    assert not pw.busy or pw._conn.poll(WALL_CAP_S), "the child's last update did not end"
    step(n)
    got = np.array(got)
    return got[got[:, 1] >= mine], n


def test_the_process_worker_averages_the_frames_it_could_not_take():
    """A 4 ms update against 1 ms frames: averaging, every frame after the first is in
    exactly one update's block, in order (the trailing ones still queued aside or sent);
    without (the same child), each update has its own frame alone."""
    from ccrobot.runtime.contact_worker import ProcessWorker

    pw = ProcessWorker(SlowCountingFake)
    on = ContactFromTensions(pw, worker="process", max_age_s=5.0)
    try:
        assert on.wait_ready(60.0)
        got, frames = _run(on, 0.0)
        off = ContactFromTensions(pw, worker="process", max_age_s=5.0, average=False)
        alone, _ = _run(off, 1.0)
    finally:
        pw.close()
    assert len(got) >= 10 and on.skipped > 50
    n, first, last = got.T
    assert n.max() > 1 and n.max() <= WORKER_AVERAGE_MAX + 1
    np.testing.assert_array_equal(last - first + 1, n)  # consecutive frames
    assert np.all(first[1:] > last[:-1])  # none twice
    # none lost, unless the child was away long enough to fill the queue (a loaded machine)
    full = n[1:] == WORKER_AVERAGE_MAX + 1
    np.testing.assert_array_equal(first[1:][~full], last[:-1][~full] + 1)
    # frames after the last result's block (to the last frame, 200 on an idle machine):
    # queued aside, or sent with the last frame (its result not collected)
    rest = frames - int(last[-1])
    done = int(n.sum()) - len(n)
    cap = WORKER_AVERAGE_MAX
    assert (len(on._between), on.observed) in ((min(rest, cap), done),
                                               (0, done + min(rest - 1, cap)))  # fmt: skip
    assert len(alone) >= 10 and off.skipped > 50
    assert set(alone[:, 0]) == {1} and off.observed == 0 and not off._between
