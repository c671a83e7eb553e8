"""The live loop on the simulated bench: estimates, statistics, and every fault of issue 12
injected, each with its expected outcome (safe state, reason, detection time, invalid
estimates, setpoints held). As-fast-as-possible runs use the sim clock, so the timings
asserted here are exact and do not depend on the load of the machine."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ccrobot.robot import load_robot
from ccrobot.runtime import loop as loop_mod
from ccrobot.runtime.estimate import Estimate, Estimator, ShapeFromTensions, TensionStage
from ccrobot.runtime.loop import run_loop
from ccrobot.runtime.sim import Faults, SimBackend
from ccrobot.runtime.watchdog import WatchdogConfig

DETECT_S = 0.050  # issue 12: every fault detected within 50 ms


def run_sim(faults=None, duration_s=2.0, realtime=False, estimator=None, watchdog=None, log=None):
    b = SimBackend("A-0g", realtime=realtime, faults=faults)
    seen = []
    est = estimator or ShapeFromTensions(load_robot(b.robot))
    with b:
        stats = run_loop(
            b,
            TensionStage(b.calibration, known_tension=b.known_tension),
            est,
            duration_s=duration_s,
            setpoints=lambda r: b.protocol_setpoints(),
            subscribers=(lambda e, s: seen.append(e),),
            watchdog=watchdog,
            log=log,
        )
    return b, stats, seen


def test_healthy_run_estimates_after_the_tare_and_no_safe_state():
    b, stats, seen = run_sim(duration_s=2.0)
    assert stats.frames == 2000 and stats.frames_dropped == 0
    assert stats.safe_state_events == []
    assert stats.rates_hz == pytest.approx({"gauges": 1000.0, "encoder": 1000.0, "ft": 1000.0})
    # the tare ends with the rest window (0.95 s); every estimate after it is valid
    first_valid = next(e.time for e in seen if e.valid)
    assert 0.9 < first_valid < 1.0
    assert all(e.valid for e in seen if e.time >= first_valid)
    assert {e.reason for e in seen if not e.valid} == {"untared"}
    # the estimate follows the bend: C1 pulled in bends the tip toward +x
    tips = np.array([e.T_base_tip[0, 3] for e in seen if e.valid])
    assert tips[-1] > tips[0] + 1e-3  # m
    assert stats.as_dict()["latency_p99_ms"] > 0


def assert_safe_state(b, stats, seen, reason, t_fault, source=None):
    assert len(stats.safe_state_events) == 1, stats.safe_state_events
    ev = stats.safe_state_events[0]
    assert ev["reason"] == reason
    if source is not None:
        assert ev["source"] == source
    assert t_fault <= ev["time_s"] <= t_fault + DETECT_S, (ev, t_fault)
    # written to the (simulated) PLC, setpoints held from then on
    assert b.safe_state and b.safe_state_writes and b.safe_state_writes[0][1] is True
    # every estimate from the trip on is invalid and says why
    after = [e for e in seen if e.time > ev["time_s"] + 0.0015]
    assert after and all(not e.valid for e in after)
    assert all(e.reason == f"safe state: {reason}" for e in after)
    return ev


def test_ft_sensor_stalling_50_ms_is_stale_data_within_50_ms():
    b, stats, seen = run_sim(Faults(stall=("ft", 1.5, 0.050)))
    ev = assert_safe_state(b, stats, seen, "stale_data", 1.5, "ft")
    assert ev["time_s"] - 1.5 == pytest.approx(0.031, abs=0.002)  # 30 ms limit, 1 ms samples


def test_gauges_stalling_50_ms_is_stale_data():
    b, stats, seen = run_sim(Faults(stall=("gauges", 1.2, 0.050)))
    assert_safe_state(b, stats, seen, "stale_data", 1.2, "gauges")


def test_ten_percent_packet_loss_trips_within_50_ms():
    wd = WatchdogConfig(loss_window=50)  # 50 ms of a 1 kHz F/T stream
    b, stats, seen = run_sim(Faults(ft_loss=0.10, loss_start=1.2, seed=3), watchdog=wd)
    assert_safe_state(b, stats, seen, "packet_loss", 1.2, "ft")


def test_one_percent_loss_and_reordering_do_not_trip():
    # the default window (350 packets): over 50 packets, 1 % loss gives 3 lost (6 %) now
    # and then; a short window detects fast but cannot tell 1 % from 5 % (docs/runtime.md)
    wd = WatchdogConfig(max_gap=5)
    faults = Faults(ft_loss=0.01, ft_reorder=0.02, loss_start=0.5, seed=1)
    b, stats, seen = run_sim(faults, duration_s=3.0, watchdog=wd)
    assert stats.safe_state_events == []
    assert stats.rates_hz["ft"] < 990  # lost and late packets were not delivered
    times = [e.time for e in seen]
    assert times == sorted(times) and len(set(times)) == len(times)


def test_plc_that_stops_answering_is_detected_at_once():
    b, stats, seen = run_sim(Faults(plc_dead_after=1.3))
    ev = assert_safe_state(b, stats, seen, "plc_not_answering", 1.3, "plc")
    assert ev["written"] is False  # the flag could not reach a dead PLC: logged as such
    held = b.setpoints.copy()
    assert np.all(np.isfinite(held))


def test_saturated_ft_axis_trips_ft_status():
    b, stats, seen = run_sim(Faults(saturate_ft_axis=(2, 1.4)))
    assert_safe_state(b, stats, seen, "ft_status", 1.4, "ft")


def test_el3164_error_bit_trips():
    b, stats, seen = run_sim(Faults(el3164_error=(5, 1.1)))
    ev = assert_safe_state(b, stats, seen, "el3164_error", 1.1, "gauges")
    assert "channel 5" in ev["detail"] and "error" in ev["detail"]


def test_setpoints_are_held_in_the_safe_state():
    b, stats, seen = run_sim(Faults(el3164_error=(0, 1.1)), duration_s=2.0)
    # the protocol keeps moving after 1.1 s; the PLC's setpoints stay where the trip left them
    sp = b.setpoints.copy()
    assert not np.allclose(b.protocol_setpoints(), sp)


FAULTS = {
    "stale_data": (Faults(stall=("ft", 1.5, 0.050)), 1.5, None),
    "packet_loss": (Faults(ft_loss=0.10, loss_start=1.2, seed=3), 1.2, WatchdogConfig(loss_window=50)),
    "plc_not_answering": (Faults(plc_dead_after=1.3), 1.3, None),
    "ft_status": (Faults(saturate_ft_axis=(2, 1.4)), 1.4, None),
    "el3164_error": (Faults(el3164_error=(5, 1.1)), 1.1, None),
}  # fmt: skip


@pytest.mark.parametrize("reason", sorted(FAULTS))
def test_each_fault_reaches_the_log_at_once_and_no_row_is_lost(tmp_path, reason):
    """The trip's own flush carries the event and every row before the trip: a process
    killed right after it (the log never closed) leaves both on disk; the closed log holds
    every row of the run."""
    from ccrobot.runtime.log import SessionLog, read_log

    faults, t_fault, wd = FAULTS[reason]
    path = tmp_path / "run.h5"
    log = SessionLog(path, {"backend": "sim"}, flush_period_s=10.0)  # no periodic flush
    flushed_at_trip = []
    enter = loop_mod._enter_safe_state

    def spy(backend, trip, stats, log_, mode):
        out = enter(backend, trip, stats, log_, mode)
        log_._q.join()  # the writer thread has written the trip's batch
        flushed_at_trip.append((dict(log_.rows_flushed), trip.time))
        return out

    loop_mod._enter_safe_state = spy
    try:
        b, stats, seen = run_sim(faults, duration_s=1.8, watchdog=wd, log=log)
    finally:
        loop_mod._enter_safe_state = enter
    assert_safe_state(b, stats, seen, reason, t_fault)
    rows, t_trip = flushed_at_trip[0]
    on_disk = read_log(log.partial_path)  # not closed: what a crash right now would leave
    assert not path.exists()  # renamed to its name only once complete
    assert on_disk.meta["complete"] is False
    assert [e["reason"] for e in on_disk.meta["safe_state_events"]] == [reason]
    g = on_disk["gauges"]
    assert g.time.size == rows["gauges"] and g.time[-1] >= t_trip - 0.0015  # s
    np.testing.assert_array_equal(g.time, np.arange(g.time.size) * 1e-3)  # none missing
    log.close()
    done = read_log(path)
    assert done.meta["complete"] is True and done["gauges"].time.size == stats.frames
    assert done["command"].time.size == stats.frames


class SlowOnce:
    """One call at ``at`` s sleeps ``stall`` s (a host stall), then calls ``inner``.
    ``t_stall`` / ``t_resume``: the backend clock when the stall began and ended."""

    def __init__(self, inner, at, stall, clock):
        self.inner, self.at, self.stall, self.clock = inner, at, stall, clock
        self.t_stall = self.t_resume = None

    busy = False  #: spin on the thread's CPU time instead of sleeping (work, not a wait)

    def _maybe_stall(self, t):
        if self.t_stall is None and t >= self.at:
            self.t_stall = self.clock()
            if self.busy:
                c0 = time.thread_time()
                while time.thread_time() - c0 < self.stall:
                    pass
            else:
                time.sleep(self.stall)
            self.t_resume = self.clock()


class SlowEstimate(SlowOnce, Estimator):
    def step(self, t, tension, reading=None) -> Estimate:
        self._maybe_stall(t)
        return self.inner.step(t, tension, reading)


class SlowSetpoints(SlowOnce):
    """The setpoint write (the safety path) works 30 ms of CPU once (a slow stage)."""

    busy = True

    def __call__(self, reading):
        self._maybe_stall(reading.frame.time)
        return self.inner()


def run_live(estimator, setpoints, b, wd, duration_s=1.3):
    with b:
        return run_loop(
            b, TensionStage(b.calibration, known_tension=b.known_tension, background=True),
            estimator, duration_s=duration_s, watchdog=wd, setpoints=setpoints,
        )  # fmt: skip


def test_a_stalled_safety_path_trips_loop_overrun():
    b = SimBackend("A-0g", realtime=True)
    slow = SlowSetpoints(b.protocol_setpoints, 1.0, 0.030, b.clock)
    # a lenient miss run so that only the overrun itself trips on a loaded test machine
    wd = WatchdogConfig(max_consecutive_misses=1000, startup_grace_s=0.5)
    stats = run_live(ShapeFromTensions(load_robot(b.robot)), slow, b, wd)
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "loop_overrun", stats.safe_state_events
    # A stalled iteration can only be judged once it returns. Its detection latency is
    # measured on the backend clock from the end of the stall (a loaded machine may
    # oversleep the 30 ms): within the 50 ms budget less the 30 ms overrun itself, so that
    # an accurate 30 ms stall is detected within 50 ms of its start.
    stalled = slow.t_resume - slow.t_stall
    assert stalled >= 0.030
    assert 0.0 < ev["time_s"] - slow.t_resume <= DETECT_S - 0.030, (ev, stalled)
    assert ev["time_s"] - slow.t_stall >= 0.020  # not before the 20 ms iteration limit
    assert stats.deadline_misses >= 1  # the stalled samples were late (some may be dropped)


def test_a_host_stall_of_the_safety_path_beyond_max_stall_trips_and_a_short_one_does_not():
    """The OS taking the CPU away (a sleep here) is judged on wall time against
    ``max_stall_s`` (100 ms), not against the 20 ms of the path's own work."""
    b = SimBackend("A-0g", realtime=True)
    short = SlowSetpoints(b.protocol_setpoints, 1.0, 0.040, b.clock)
    short.busy = False
    wd = WatchdogConfig(max_consecutive_misses=1000, startup_grace_s=0.5, max_stall_s=0.5)
    stats = run_live(ShapeFromTensions(load_robot(b.robot)), short, b, wd)
    assert short.t_resume - short.t_stall >= 0.040 and stats.safe_state_events == []
    b = SimBackend("A-0g", realtime=True)
    long = SlowSetpoints(b.protocol_setpoints, 1.0, 0.150, b.clock)
    long.busy = False
    wd = WatchdogConfig(max_consecutive_misses=1000, startup_grace_s=0.5, max_stall_s=0.1)
    stats = run_live(ShapeFromTensions(load_robot(b.robot)), long, b, wd)
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "loop_overrun" and "stalled" in ev["detail"], ev
    assert 0.0 < ev["time_s"] - long.t_resume <= 0.020, ev


def test_a_stalled_estimate_is_no_trip_and_later_estimates_are_skipped_while_behind():
    """The safety path never waits for estimation: a 40 ms estimate leaves the loop 40 ms
    behind; it is not an overrun, and the estimates of the late readings are skipped
    (the newest one republished) until the loop has caught up."""
    b = SimBackend("A-0g", realtime=True)
    slow = SlowEstimate(ShapeFromTensions(load_robot(b.robot)), 1.0, 0.040, b.clock)
    # 35 ms per iteration: the 40 ms estimate would trip if it were judged; an OS stall of
    # a loaded test machine (often 20-30 ms) does not
    wd = WatchdogConfig(max_consecutive_misses=1000, startup_grace_s=0.5, max_iteration_s=0.035)
    stats = run_live(slow, lambda r: b.protocol_setpoints(), b, wd)
    assert slow.t_resume - slow.t_stall >= 0.040
    assert stats.safe_state_events == []
    assert stats.estimates_skipped >= 1  # the readings that were late when their turn came
    assert stats.estimates_valid > 0 and stats.estimate_rate_hz > 0


def test_the_tare_is_a_phase_of_the_run_in_the_stats_and_the_log(tmp_path):
    """taring from the first reading until the tensions are tared (every estimate of it
    untared, by the stage), then running; stats and the log's meta carry the changes."""
    from ccrobot.runtime.log import SessionLog, read_log

    log = SessionLog(tmp_path / "run.h5", {"backend": "sim"})
    b, stats, seen = run_sim(duration_s=1.5, log=log)
    log.close()
    assert [p["phase"] for p in stats.phases] == ["taring", "running"]
    t_run = stats.phases[1]["time_s"]
    first_valid = next(e.time for e in seen if e.valid)
    assert stats.phases[0]["time_s"] == 0.0 and t_run == first_valid
    assert stats.tare_s == pytest.approx(t_run) and 0.9 < stats.tare_s < 1.0  # s
    assert {e.reason for e in seen if e.time < t_run} == {"untared"}
    assert all(e.stage == "shape" and e.status == -1 for e in seen if e.time < t_run)
    assert read_log(tmp_path / "run.h5").meta["phases"] == stats.as_dict()["phases"]


def test_a_trip_while_taring_goes_to_the_safe_state_and_never_runs():
    b, stats, seen = run_sim(Faults(el3164_error=(5, 0.5)), duration_s=1.5)
    assert [p["phase"] for p in stats.phases] == ["taring", "safe_state"]
    assert stats.phases[1]["time_s"] == stats.safe_state_events[0]["time_s"]
    assert stats.as_dict()["tare_s"] is None and not any(e.valid for e in seen)


def test_a_recordings_own_tensions_are_tared_by_the_tension_stage():
    """A noise-free recording holds calibrated tensions and no gauge counts: the tension
    stage (not the loop) says the tare is done."""
    from ccrobot.twin.sensors import tension_calibration

    ts = TensionStage(tension_calibration(0)[1])
    assert not ts.tared
    t = ts.recorded([1.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    assert ts.tared and t.dtype == float and t.shape == (8,)
