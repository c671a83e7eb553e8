"""The contact estimator (perception issue) in the loop, through ``ContactFromTensions``, with a
small fake that implements its interface (``update(frame) -> ContactEstimate``): the frame it
gets carries the loop's tared tensions and the reading's wrench; its result fills the
Estimate (force, band, pose, status, validity); the safe state still invalidates it; the
``estimate`` stream is logged row for row; ``ccrobot run`` picks it."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest

from ccrobot import frames
from ccrobot.estimation import ContactEstimate, EstimateStatus
from ccrobot.frames import Frame, Spec
from ccrobot.runtime import session as session_mod
from ccrobot.runtime.backend import Reading
from ccrobot.runtime.contact_stage import ContactFromTensions, estimate_row
from ccrobot.runtime.estimate import NO_RESULT, ShapeFromTensions
from ccrobot.runtime.log import SessionLog, read_log
from ccrobot.runtime.loop import run_loop
from ccrobot.runtime.session import RunOptions, run_session
from ccrobot.runtime.sim import Faults, SimBackend
from ccrobot.runtime.tension import TensionStage
from runtime.paced import paced_loop
from runtime.worker_fakes import (
    _GAIN,
    BrokenFactory,
    FakeContactEstimator,
    SlowFake,
    SlowForceFake,
)

ESTIMATE_SPECS = {
    "force": Spec((3,), "f", "N", "contact force, base frame"),
    "force_std": Spec((3,), "f", "N", "standard deviation of the force"),
    "s": Spec((), "f", "m", "contact location"),
    "s_low": Spec((), "f", "m", "location band, low"),
    "s_high": Spec((), "f", "m", "location band, high"),
    "theta": Spec((), "f", "rad", "contact angle"),
    "contact": Spec((), "b", "1", "contact detected"),
    "observable": Spec((), "b", "1", "contact observable"),
    "T_base_tip": Spec((4, 4), "f", "m", "estimated tip pose"),
    "status": Spec((), "iu", "1", "estimator status"),
    "valid": Spec((), "b", "1", "estimate valid"),
}


@pytest.fixture
def estimate_schema(monkeypatch):
    """The perception issue's ``estimate`` stream in the session schema (as it will be)."""
    if "estimate" not in frames.SCHEMA:
        monkeypatch.setitem(frames.SCHEMA, "estimate", ESTIMATE_SPECS)
    return frames.SCHEMA["estimate"]


def reading(tension_counts_time=0.1, wrench=(0.1, 0.2, 0.3, 0.0, 0.0, 0.0)):
    fr = Frame(tension_counts_time, {"ft": 0.1}, gauge_counts=np.full(8, 1000.0),
               wrench=np.asarray(wrench))  # fmt: skip
    return Reading(fr, 0.0, {"gauges": 1, "ft": 1})


def test_the_adapter_passes_the_loops_tensions_and_fills_the_estimate():
    fake = FakeContactEstimator()
    stage = ContactFromTensions(fake)
    tension = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
    est = stage.step(0.1, tension, reading())
    got = fake.frames[-1]
    np.testing.assert_array_equal(got.tension, tension)  # the loop's tared tensions
    np.testing.assert_array_equal(got.wrench, [0.1, 0.2, 0.3, 0, 0, 0])  # as read
    np.testing.assert_array_equal(got.gauge_counts, np.full(8, 1000.0))
    assert est.valid and est.reason == "" and est.status == 0
    np.testing.assert_allclose(est.contact_force, [0.2, 0.0, 0.0], atol=1e-15)  # N
    assert est.contact_s == pytest.approx((0.018, 0.022))  # m
    assert est.T_base_tip[0, 3] == pytest.approx(2e-4) and est.contact.theta == 0.5
    # no contact: the force is still published, no band
    est = stage.step(0.2, np.full(8, 0.5), reading(0.2))
    assert est.valid and est.contact_s is None and est.contact_force[0] == 0.0
    # flagged tensions: invalid with the estimator's reason, no force
    est = stage.step(0.3, np.full(8, np.nan), reading(0.3))
    assert not est.valid and est.reason == "flagged tensions" and est.contact_force is None
    # in the safe state: invalid, no force shown, the raw result kept for the log
    inv = stage.step(0.4, tension, reading(0.4)).invalidated("safe state: stale_data")
    assert not inv.valid and inv.contact_force is None and inv.contact is not None
    stage.reset()
    assert fake.resets == 1


def test_an_estimator_that_raises_gives_an_invalid_estimate_not_a_dead_loop():
    class Broken(FakeContactEstimator):
        def update(self, frame):
            raise RuntimeError("boom")

    est = ContactFromTensions(Broken()).step(0.1, np.full(8, 1.0), reading())
    assert not est.valid and "RuntimeError: boom" in est.reason
    with pytest.raises(TypeError, match="has no update"):
        ContactFromTensions(object())


def test_the_loop_logs_the_estimate_stream_row_for_row(tmp_path, estimate_schema):
    b = SimBackend("A-0g", realtime=False, faults=Faults(el3164_error=(3, 1.3)))
    fake = FakeContactEstimator()
    seen = []
    log = SessionLog(tmp_path / "run.h5", {"backend": "sim"}, flush_period_s=0.1)
    with b:
        stats = run_loop(b, TensionStage(b.calibration, known_tension=b.known_tension),
                         ContactFromTensions(fake), duration_s=1.6, log=log,
                         subscribers=(lambda e, s: seen.append(e),))  # fmt: skip
    log.close()
    rec = read_log(tmp_path / "run.h5")
    e = rec["estimate"]
    assert stats.frames == len(seen) == 1600
    np.testing.assert_array_equal(e["valid"], [x.valid for x in seen if x.contact is not None])
    # after the tare (0.95 s) the fake ran on every reading with its tensions
    ran = [x for x in seen if x.contact is not None]
    assert len(ran) == len(fake.frames) and 600 < len(ran) < 700
    # one row per contact estimate (none where the estimator did not run: before the tare)
    np.testing.assert_array_equal(e.time, [x.time for x in ran])
    np.testing.assert_array_equal(e["force"], np.array([x.contact.force for x in ran]))
    # the EL3164 error at 1.3 s: safe state, every later row invalid (never silently stale)
    assert stats.safe_state_events[0]["reason"] == "el3164_error"
    late = e.time > stats.safe_state_events[0]["time_s"] + 0.0015
    assert late.any() and not e["valid"][late].any()
    assert e["valid"][(e.time > 1.0) & (e.time < 1.29)].all()


def test_ccrobot_run_picks_the_contact_estimator_when_there_is_one(tmp_path, monkeypatch,
                                                                    estimate_schema):  # fmt: skip
    monkeypatch.setattr(session_mod, "_contact_estimator_class", lambda: None)
    with pytest.raises(ValueError, match="ContactEstimator is not in this installation"):
        run_session(RunOptions(backend="sim", realtime=False, duration_s=0.1, estimate="contact"))
    made = []

    def factory(robot, **options):
        made.append(FakeContactEstimator(robot, **options))
        return made[-1]

    monkeypatch.setattr(session_mod, "_contact_estimator_class", lambda: factory)
    log = tmp_path / "run.h5"
    stats = run_session(RunOptions(backend="sim", realtime=False, duration_s=1.2, log=str(log)))
    rec = read_log(log)
    assert rec.meta["estimate"] == "contact"  # the default: the sim bench has an F/T stream
    # no rig constant from the simulated drive (the bench's truth): the estimator takes the
    # cable compliance from the robot file
    assert made and "cable_compliance" not in made[0].options
    # the rest window reaches it with the rest tensions (its own F/T tare), marked untared
    rest = [f for f in made[0].frames if f.time < 0.9]
    assert len(rest) > 800 and all(np.array_equal(f.tension, rest[0].tension) for f in rest)
    e = rec["estimate"]
    assert np.all(e["status"][e.time < 0.9] == 2) and not e["valid"][e.time < 0.9].any()
    assert stats.estimates_valid > 0 and e.time.size == len(made[0].frames)
    stats = run_session(RunOptions(backend="sim", realtime=False, duration_s=0.2,
                                   estimate="shape", log=str(tmp_path / "shape.h5")))  # fmt: skip
    assert read_log(tmp_path / "shape.h5").meta["estimate"] == "shape"


def test_the_untared_estimate_is_marked_by_the_stage_in_its_own_code_set():
    """While the tensions are not tared the loop asks the stage: the contact stage answers
    EstimateStatus.UNTARED (its row too), the shape stage NO_RESULT (no solve ran, the
    solver's Status has no untared code); each estimate names its stage's code set."""
    from ccrobot.robot import load_robot
    from ccrobot.statics import Status

    fake = FakeContactEstimator()
    rest = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
    stage = ContactFromTensions(fake, rest_tension=rest)
    est = stage.untared(0.1, np.full(8, 2.0), reading())
    assert (est.valid, est.reason, est.status) == (False, "untared", EstimateStatus.UNTARED)
    assert est.stage == "contact" and est.status_name == "untared"
    assert stage.status_codes is EstimateStatus
    np.testing.assert_array_equal(fake.frames[-1].tension, rest)  # its F/T tare's frame
    row = estimate_row(est)
    assert row["status"] == EstimateStatus.UNTARED and not row["valid"]
    assert set(row) == set(frames.SCHEMA["estimate"])  # every field of the one list
    # a valid no-contact estimate reads as NO_CONTACT, never as the solver's MAX_ITERATIONS
    nc = stage._estimate(0.2, rest, dataclasses.replace(fake.update(Frame(0.2, tension=rest)),
                                                        status=1, contact=False))  # fmt: skip
    assert nc.status_name == "no_contact" and Status(1).name == "MAX_ITERATIONS"
    shape = ShapeFromTensions(load_robot("dual"), full_output=False)
    u = shape.untared(0.1, rest, None)
    assert (u.valid, u.reason, u.status, u.stage) == (False, "untared", NO_RESULT, "shape")
    assert shape.status_codes is Status and u.status_name == "no_result"
    p = shape.pending(0.0, None, "no gauge sample yet")
    assert not p.fresh and p.status == NO_RESULT and np.isnan(p.tension).all()


def test_threaded_mode_publishes_the_newest_result_and_marks_old_ones_invalid():
    """A slow estimator on its worker thread: the loop never waits for it; what is published
    is its newest finished estimate with the time of the frame it came from, invalid once
    that frame is older than max_age_s."""
    import threading
    import time as _time

    class Slow(FakeContactEstimator):
        def update(self, frame):
            self.thread = threading.current_thread().name
            _time.sleep(0.02)  # 20 ms per update, 20 loop periods
            return super().update(frame)

    fake = Slow()
    stage = ContactFromTensions(fake, worker="thread", max_age_s=0.5)
    tension = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
    try:
        first = stage.step(0.0, tension, reading(0.0))
        assert not first.valid and first.reason == "contact estimate pending"
        # 200 ms of a 1 kHz loop (the frames 1 ms apart from 1 ms on)
        out, per_step = paced_loop(lambda k: stage.step((k + 1) * 1e-3, tension,
                                                        reading((k + 1) * 1e-3)), 199)  # fmt: skip
        assert per_step < 0.009  # s: the loop does not wait 20 ms per update
        valid = [e for e in out if e.valid]
        assert valid and fake.thread == "contact-estimator"
        assert all(e.time <= k * 1e-3 for k, e in enumerate(out, 1))  # the frame's own time
        assert 2 <= stage.updates < 60 and stage.skipped > 100  # older frames dropped
        # the estimator stops: what is published ages and turns invalid
        stage.close()
        last = max(e.time for e in valid)
        old = stage.step(last + 0.6, tension, reading(last + 0.6))
        assert not old.valid and "ms old > 500 ms" in old.reason and old.contact_force is None
    finally:
        stage.close()


def test_the_real_contact_estimator_runs_in_the_loop_and_is_logged(tmp_path):
    """ccrobot.estimation.ContactEstimator (perception issue) on the simulated bench, as fast
    as possible (every frame inline): it tares over the rest window, then estimates; the
    estimate stream holds one row per update."""
    pytest.importorskip("ccrobot.estimation")
    log = tmp_path / "contact.h5"
    stats = run_session(RunOptions(backend="sim", protocol="contact", realtime=False,
                                   duration_s=1.3, estimate="contact", log=str(log)))  # fmt: skip
    rec = read_log(log)
    e = rec["estimate"]
    assert rec.meta["estimate"] == "contact" and stats.safe_state_events == []
    assert e.time.size >= 1200  # every reading after the first gauge sample
    assert np.all(np.diff(e.time) > 0)
    tared = e.time > 1.0  # the tension tare closes with the rest window (0.95 s)
    assert e["valid"][tared].mean() > 0.9, np.unique(e["status"][tared], return_counts=True)
    assert not e["valid"][e.time < 0.9].any() and np.all(e["status"][e.time < 0.9] == 2)
    assert np.all(np.isfinite(e["force"][tared & e["valid"]]))


def test_the_worker_process_never_competes_with_the_loop_for_a_cpu():
    """Never SCHED_FIFO: by default normal scheduling at niceness NICE (a SCHED_FIFO loop
    preempts it at once); "idle": SCHED_IDLE (any waking task preempts it)."""
    import os

    from ccrobot.runtime.contact_worker import NICE, ProcessWorker

    with pytest.raises(ValueError, match="scheduling = 'fifo'"):
        ProcessWorker(SlowFake, scheduling="fifo")
    for policy, want in (("nice", os.SCHED_OTHER), ("idle", os.SCHED_IDLE)):
        w = ProcessWorker(SlowFake) if policy == "nice" else ProcessWorker(SlowFake,
                                                                           scheduling=policy)  # fmt: skip
        try:
            assert w.wait_ready(60.0) and w.scheduling == policy
            assert os.sched_getscheduler(w._proc.pid) == want
            parent = os.getpriority(os.PRIO_PROCESS, 0)
            assert os.getpriority(os.PRIO_PROCESS, w._proc.pid) == min(parent + NICE, 19)
        finally:
            w.close()


def test_process_worker_runs_the_estimator_in_a_child_and_drops_old_frames():
    from ccrobot.runtime.contact_worker import ProcessWorker

    stage = ContactFromTensions(ProcessWorker(SlowFake), worker="process", max_age_s=0.2)
    tension = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
    try:
        assert stage.wait_ready(60.0)
        # 300 ms of a 1 kHz loop, and on until the child's tenth update (a busy machine)
        out, per_step = paced_loop(lambda k: stage.step(k * 1e-3, tension, reading(k * 1e-3)),
                                   300, lambda out: stage.updates >= 10, "10 child updates")  # fmt: skip
        assert per_step < 0.003  # s: never waits for the 5 ms updates
        valid = [e for e in out if e.valid]
        assert len(valid) > 100 and stage.updates >= 10 and stage.skipped > 100
        np.testing.assert_allclose(valid[-1].contact_force, [0.2, 0.0, 0.0], atol=1e-12)  # N
        assert all(e.time <= k * 1e-3 for k, e in enumerate(out))  # its frame's time
    finally:
        stage.close()
    broken = ContactFromTensions(ProcessWorker(BrokenFactory), worker="process")
    with pytest.raises(RuntimeError, match="ValueError: no robot file"):
        broken.wait_ready(60.0)
    broken.close()


def test_the_real_time_loop_runs_the_real_contact_estimator_in_a_process(tmp_path):
    pytest.importorskip("ccrobot.estimation")
    from ccrobot.runtime.watchdog import WatchdogConfig

    lenient = WatchdogConfig(max_consecutive_misses=100_000, max_iteration_s=1.0)  # loaded CI
    log = tmp_path / "rt.h5"
    # 4 s of the loop, and on until the child's 12th estimate of a tared frame: on a busy
    # machine the child (niceness 10) makes fewer a second; a 60 s cap
    stop, seen = threading.Event(), {"t0": None, "made": 0}

    def enough(est, stats):
        now = time.monotonic()
        seen["t0"] = seen["t0"] or now
        seen["made"] += bool(est.fresh and est.time > 1.1)
        if now - seen["t0"] >= 4.0 and seen["made"] >= 12:
            stop.set()

    stats = run_session(RunOptions(backend="sim", protocol="contact", realtime=True,
                                   duration_s=60.0, estimate="contact", log=str(log),
                                   watchdog=lenient), stop=stop, sinks=(enough,))  # fmt: skip
    assert stop.is_set(), f"{seen['made']} estimates of tared frames in 60 s"
    e = read_log(log)["estimate"]
    assert stats.safe_state_events == [], stats.safe_state_events
    # results of the child (its rate depends on the machine's load: > 10 in 3 s tared; the
    # child starts and loads its kernels while the loop tares)
    assert e.time.size > 10 and np.all(np.diff(e.time) > 0)
    assert e["valid"][e.time > 1.1].mean() > 0.8  # after the tension tare (0.95 s)
    # counted: the estimates the child made once the tensions were tared (not the frames)
    made = stats.estimates_valid + stats.estimates_invalid
    assert stats.estimates_valid > 0.8 * made and made > 10
    assert stats.estimate_rate_hz == pytest.approx(made / (stats.sim_time_s - 0.95), rel=0.2)
    # the frames between the child's estimates carry the force-only path's force
    assert 0 < stats.estimates_force_only <= stats.frames - made


def test_the_estimate_row_carries_the_published_validity_not_the_estimators():
    """In the safe state the loop invalidates what the estimator called valid: the logged
    row says invalid (never a row a reader would take as usable), the rest as estimated."""
    stage = ContactFromTensions(FakeContactEstimator())
    est = stage.step(0.1, np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5]), reading())
    assert est.valid and estimate_row(est)["valid"]
    row = estimate_row(est.invalidated("safe state: stale_data"))
    assert est.contact.valid and row["valid"] is False
    np.testing.assert_array_equal(row["force"], est.contact.force)
    assert row["status"] == est.contact.status == 0


def _wrench(k):
    return (0.01 * (k % 7 + 1), -0.02, 0.03, 0.0, 0.0, 0.0)  # N, N m: changes every frame


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_frames_between_full_estimates_carry_the_force_only_force(worker):
    """With a worker, each frame between two full estimates gets its own force from the
    estimator's force-only snapshot (here a known gain): at the frame's own time, not fresh,
    with the newest full estimate's band and pose and no full result (the log's rows stay
    one per full estimate); force_only=False publishes the full estimates only."""
    from ccrobot.runtime.contact_worker import ProcessWorker

    tension = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])
    for force_only in (True, False):
        est = ProcessWorker(SlowForceFake) if worker == "process" else SlowForceFake()
        stage = ContactFromTensions(est, worker=worker, max_age_s=0.2, force_only=force_only)
        try:
            stage.wait_ready(60.0)
            # 250 ms of a 1 kHz loop, 5 ms per full estimate, and on until the eleventh
            # full estimate (a busy machine)
            out, _ = paced_loop(
                lambda k, s=stage: (k, s.step(k * 1e-3, tension, reading(k * 1e-3, _wrench(k)))),
                250, lambda out: sum(e.valid and e.contact is not None for _, e in out) > 10,
                "11 full estimates")  # fmt: skip
        finally:
            stage.close()
        between = [(k, e) for k, e in out if e.valid and not e.fresh and e.contact is None]
        full = [e for _, e in out if e.valid and e.contact is not None]
        assert len(full) > 10
        if not force_only:
            assert not between and stage.force_only_updates == 0
            continue
        assert len(between) > 100 and stage.force_only_updates == len(between)
        for k, e in between:
            assert e.time == k * 1e-3 and e.status == EstimateStatus.OK  # its own frame
            assert e.force_only and not any(x.force_only for x in full)
            want = _GAIN @ np.asarray(_wrench(k))
            np.testing.assert_allclose(e.contact_force, want, rtol=0, atol=1e-15)  # N
            assert e.contact_s == pytest.approx((0.018, 0.022))  # m: the full estimate's
            assert e.T_base_tip is not None and e.T_base_tip.shape == (4, 4)
    with pytest.raises(ValueError, match="force_only = 1"):
        ContactFromTensions(FakeContactEstimator(), force_only=1)


def test_a_stale_or_flagged_ft_sample_publishes_the_full_estimate_as_it_is():
    """The force-only path never runs on an F/T sample older than max_age_s or a flagged
    one: the newest full estimate is published again instead (not fresh, its own time)."""
    import time as _time

    class Slower(SlowForceFake):
        def update(self, frame):
            _time.sleep(0.05)  # the steps below run well inside one update
            return FakeContactEstimator.update(self, frame)

    stage = ContactFromTensions(Slower(), worker="thread", max_age_s=0.2)
    tension = np.array([3.0, 0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5])

    def at(t, ft_stamp, wrench):
        fr = Frame(t, {"ft": ft_stamp}, gauge_counts=np.full(8, 1000.0), wrench=np.asarray(wrench))
        return stage.step(t, tension, Reading(fr, 0.0, {"gauges": 1, "ft": 1}))

    try:
        at(0.0, 0.0, _wrench(0))
        for _ in range(400):
            if stage._done is not None:
                break
            _time.sleep(0.005)
        t_full = stage._done[0]
        assert at(0.01, 0.01, _wrench(1)).fresh  # the full estimate, published once
        fo = at(0.02, 0.02, _wrench(2))  # between: the force-only path
        assert fo.contact is None and fo.time == 0.02 and stage.force_only_updates == 1
        for e in (at(0.03, 0.03 - 0.25, _wrench(3)), at(0.04, 0.04, np.full(6, np.nan))):
            assert e.valid and not e.fresh and e.contact is not None and e.time == t_full
        assert stage.force_only_updates == 1
    finally:
        stage.close()


class ObservingFake(FakeContactEstimator):
    """The fake with the estimator's ``observe(frame)``: it counts the frames between
    updates and says how many each update averaged (``observed_per_update``)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.observed: list[Frame] = []
        self.observed_per_update: list[int] = []
        self._since = 0

    def observe(self, frame: Frame) -> None:
        self.observed.append(frame)
        self._since += 1

    def update(self, frame: Frame) -> ContactEstimate:
        self.observed_per_update.append(self._since)
        self._since = 0
        return super().update(frame)


@pytest.mark.parametrize("average", [True, False])
def test_decimated_readings_reach_the_estimators_observe_inline(average):
    """``run_loop(estimate_every=4)``: each of the three readings between two estimates is
    handed to the contact estimator's ``observe`` (with the loop's tensions) when the stage
    averages (the default), none when it does not."""
    b = SimBackend("A-0g", realtime=False)
    fake = ObservingFake()
    stage = ContactFromTensions(fake, average=average)
    with b:
        run_loop(b, TensionStage(b.calibration, known_tension=b.known_tension), stage,
                 duration_s=1.3, estimate_every=4)  # fmt: skip
    tared = fake.observed_per_update[1:]  # (the first update follows the tare)
    assert len(tared) > 60
    if average:
        assert set(tared) == {3} and stage.observed == len(fake.observed)
        assert all(f.tension is not None and f.wrench is not None for f in fake.observed)
    else:
        assert not fake.observed and stage.observed == 0


def test_the_contact_stage_refuses_a_bad_average():
    with pytest.raises(ValueError, match="average = 1"):
        ContactFromTensions(FakeContactEstimator(), average=1)
