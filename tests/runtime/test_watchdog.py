"""Watchdogs on an injected clock: each fault, its expected outcome, detection within 50 ms.

Every scenario runs a simulated 1 kHz host loop (``Loop``) that calls ``check`` each
iteration, the way the live loop will; the fault starts at ``T_FAULT`` and the trip must come
within ``DETECT_S`` of it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.runtime.watchdog import Fault, SafeState, Watchdog, WatchdogConfig
from ccrobot.sensing.el3164 import STATUS_ERROR, STATUS_OVERRANGE, STATUS_TXPDO_TOGGLE

DETECT_S = 0.050  # s: issue 12's detection bound
T_FAULT = 1.0  # s: every scenario's fault starts here
DT = 0.001  # s: simulated loop period


class Clock:
    def __init__(self, t=0.0):
        self.t = t

    def __call__(self):
        return self.t


def make(sources=("ft", "gauges"), watch_plc=False, **cfg):
    clock = Clock()
    wd = Watchdog(WatchdogConfig(**cfg), sources=sources, watch_plc=watch_plc, clock=clock)
    return wd, clock


def run_loop(wd, clock, step, t_end=T_FAULT + 0.5):
    """Advance the clock by DT; ``step(t)`` feeds the watchdog; ``check`` each iteration."""
    while clock.t < t_end and wd.tripped is None:
        clock.t = round(clock.t + DT, 9)
        step(clock.t)
        wd.check()
    return wd.tripped


def healthy(wd, t):
    for source in ("ft", "gauges"):
        wd.note_sample(source, t)


def assert_detected(trip, reason, source):
    assert isinstance(trip, SafeState)
    assert trip.reason is reason and trip.source == source
    assert T_FAULT <= trip.time <= T_FAULT + DETECT_S


# -- stale data --------------------------------------------------------------------------------


def test_healthy_sources_never_trip():
    wd, clock = make(watch_plc=True)

    def step(t):
        healthy(wd, t)
        wd.note_plc_answer(True, t)
        wd.note_loop(t - 0.0004, t)

    assert run_loop(wd, clock, step) is None
    assert wd.events == [] and wd.deadline_misses == 0


@pytest.mark.parametrize("stalled", ["ft", "gauges"])
def test_a_stalled_source_is_stale_after_30_ms(stalled):
    wd, clock = make()

    def step(t):
        for source in ("ft", "gauges"):
            if source != stalled or t < T_FAULT:
                wd.note_sample(source, t)

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.STALE_DATA, stalled)
    assert trip.time - T_FAULT == pytest.approx(0.031, abs=1.5e-3)  # first check past 30 ms
    assert "ms old > 30.0 ms" in trip.detail


def test_the_stale_threshold_is_exact():
    wd, clock = make(sources=["ft"], stale_after_s=0.030, startup_grace_s=0.0)
    wd.note_sample("ft", 0.100)
    assert wd.check(0.130) is None  # exactly 30 ms old: not yet
    assert wd.check(0.1301).reason is Fault.STALE_DATA


def test_a_source_that_never_starts_trips_after_the_grace():
    wd, clock = make(sources=["ft"], startup_grace_s=0.2)
    assert wd.check(0.229) is None
    trip = wd.check(0.231)
    assert trip.reason is Fault.STALE_DATA and "no sample yet" in trip.detail


def test_unknown_source_is_rejected():
    wd, _ = make(sources=["ft"])
    with pytest.raises(ValueError, match="source = 'gauge'"):
        wd.note_sample("gauge", 0.0)


# -- latch and reset ---------------------------------------------------------------------------


def test_a_trip_latches_until_reset():
    wd, clock = make(sources=["ft"], startup_grace_s=0.0)
    wd.note_sample("ft", 0.0)
    first = wd.check(0.05)
    assert first.reason is Fault.STALE_DATA
    wd.note_sample("ft", 0.06)  # the data come back ...
    wd.note_ft_status([0x4], t=0.061)  # ... and a second fault happens
    assert wd.check(0.062) is first  # still the first trip: latched
    assert wd.events == [first]
    wd.reset(0.07)
    assert wd.tripped is None
    wd.note_sample("ft", 0.07)
    assert wd.check(0.08) is None
    second = wd.note_ft_status([0x4], t=0.081)
    assert second.reason is Fault.FT_STATUS and wd.events == [first, second]


# -- packet loss -------------------------------------------------------------------------------


def stream_7khz(wd, loss_every, t):
    """One loop iteration of a 7 kHz stream: 7 packets, every ``loss_every``-th one lost."""
    step = round(t / DT)
    lost = 0
    if loss_every and t >= T_FAULT:
        lost = len([k for k in range(7 * step, 7 * step + 7) if k % loss_every == 0])
    wd.note_packets("ft", received=7 - lost, lost=lost, t=t)
    healthy(wd, t)


@pytest.mark.parametrize("loss_every", [10, 5])  # 10 %, 20 %
def test_packet_loss_above_the_threshold_trips_within_50_ms(loss_every):
    wd, clock = make(max_loss_rate=0.05, loss_window=350)
    trip = run_loop(wd, clock, lambda t: stream_7khz(wd, loss_every, t))
    assert_detected(trip, Fault.PACKET_LOSS, "ft")
    assert "loss rate" in trip.detail


@pytest.mark.parametrize("loss_every", [100, 50])  # 1 %, 2 %: counted, below the threshold
def test_packet_loss_below_the_threshold_does_not_trip(loss_every):
    wd, clock = make(max_loss_rate=0.05, loss_window=350)
    assert run_loop(wd, clock, lambda t: stream_7khz(wd, loss_every, t), t_end=3.0) is None


def test_one_long_gap_trips_at_once():
    wd, clock = make(max_gap=50)
    assert wd.note_packets("ft", received=1000, lost=50, t=0.5) is None  # 50: at the limit
    trip = wd.note_packets("ft", received=1, lost=51, t=0.6)
    assert trip.reason is Fault.PACKET_LOSS and trip.time == 0.6 and "gap of 51" in trip.detail


def test_negative_packet_counts_are_rejected():
    wd, _ = make()
    with pytest.raises(ValueError, match="lost = -1"):
        wd.note_packets("ft", received=1, lost=-1)


# -- F/T status, EL3164 bits ---------------------------------------------------------------------


def test_ft_status_nonzero_trips_within_50_ms():
    wd, clock = make()

    def step(t):
        healthy(wd, t)
        wd.note_ft_status(np.full(7, 0x20000 if t >= T_FAULT else 0, dtype=np.uint32), t=t)

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.FT_STATUS, "ft")
    assert "0x00020000" in trip.detail and "7 sample(s)" in trip.detail


def gauge_block(n=4, counts=12000, status=0):
    c = np.full((n, 8), counts, dtype=float)
    s = np.zeros((n, 8), dtype=np.uint16)
    s[1::2] |= STATUS_TXPDO_TOGGLE  # a live terminal toggles
    return c, s | np.uint16(status)


@pytest.mark.parametrize(
    ("make_block", "names"),
    [
        (lambda: gauge_block(status=STATUS_ERROR), "error"),
        (
            lambda: gauge_block(counts=0x7FFF, status=STATUS_OVERRANGE | STATUS_ERROR),
            "saturated,overrange,error",
        ),
        (lambda: gauge_block(counts=0x7FFF), "saturated"),
        (lambda: (np.full((4, 8), np.nan), gauge_block()[1]), "nan"),
    ],
)
def test_el3164_error_bits_trip_within_50_ms(make_block, names):
    wd, clock = make()

    def step(t):
        healthy(wd, t)
        counts, status = make_block() if t >= T_FAULT else gauge_block()
        wd.note_el3164(counts, status, t=t)

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.EL3164_ERROR, "gauges")
    assert f"channel 0: {names} " in trip.detail


def test_el3164_limit_bits_and_a_missing_toggle_do_not_trip():
    wd, _ = make()
    counts, status = gauge_block(status=0b0101 << 2)  # limit 1 and limit 2 "exceeded"
    status &= ~np.uint16(STATUS_TXPDO_TOGGLE)  # toggle stuck: the stale-data check's job
    assert wd.note_el3164(counts, status, t=0.1) is None


# -- PLC -----------------------------------------------------------------------------------------


def test_a_failed_ads_request_trips_at_once():
    wd, clock = make(watch_plc=True)

    def step(t):
        healthy(wd, t)
        wd.note_plc_answer(t < T_FAULT, t, detail="ADSError 1861 timeout elapsed")

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.PLC_NOT_ANSWERING, "plc")
    assert trip.time == T_FAULT and "1861" in trip.detail


def test_a_plc_that_goes_silent_trips_within_50_ms():
    wd, clock = make(watch_plc=True, plc_timeout_s=0.030)

    def step(t):
        healthy(wd, t)
        if t < T_FAULT:  # after T_FAULT the requests hang: no answer, no error either
            wd.note_plc_answer(True, t)

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.PLC_NOT_ANSWERING, "plc")
    assert "no answer for" in trip.detail


# -- host loop -----------------------------------------------------------------------------------


def test_one_long_iteration_trips():
    wd, _ = make(loop_period_s=0.001, max_iteration_s=0.020)
    assert wd.note_loop(0.0, 0.019) is None  # a miss, not yet an overrun
    trip = wd.note_loop(1.0, 1.021)
    assert trip.reason is Fault.LOOP_OVERRUN and trip.time == 1.021
    assert "21.0 ms" in trip.detail and wd.deadline_misses == 2


def test_with_cpu_time_the_work_is_judged_and_the_wall_time_against_max_stall():
    wd, _ = make(loop_period_s=0.001, max_iteration_s=0.020, max_stall_s=0.100)
    assert wd.note_loop(1.0, 1.060, cpu=0.0002) is None  # 60 ms preempted: a miss, no trip
    assert wd.deadline_misses == 1
    trip = wd.note_loop(2.0, 2.120, cpu=0.0002)
    assert trip.reason is Fault.LOOP_OVERRUN and "stalled 120.0 ms" in trip.detail
    wd, _ = make(loop_period_s=0.001, max_iteration_s=0.020, max_stall_s=0.100)
    trip = wd.note_loop(1.0, 1.030, cpu=0.021)  # 21 ms of its own work
    assert trip.reason is Fault.LOOP_OVERRUN and "work took 21.0 ms" in trip.detail
    wd, _ = make(loop_period_s=0.001, max_consecutive_misses=3, max_stall_s=0.100)
    for i in range(5):  # late every time (preempted), little work: no run of misses
        assert wd.note_loop(1.0 + i * 0.01, 1.0 + i * 0.01 + 0.005, cpu=0.0001) is None


def test_no_loop_overrun_in_the_start_up_grace():
    wd, _ = make(loop_period_s=0.001, max_iteration_s=0.020, startup_grace_s=0.5)
    assert wd.note_loop(0.2, 0.3) is None  # 100 ms, in the grace: a miss, no trip
    assert wd.deadline_misses == 1
    trip = wd.note_loop(0.6, 0.63)  # 30 ms after the grace
    assert trip.reason is Fault.LOOP_OVERRUN and trip.time == 0.63


def test_a_run_of_deadline_misses_trips_within_50_ms():
    wd, clock = make(loop_period_s=0.001, max_consecutive_misses=10)

    def step(t):
        healthy(wd, t)
        wd.note_loop(t - (0.0015 if t >= T_FAULT else 0.0005), t)

    trip = run_loop(wd, clock, step)
    assert_detected(trip, Fault.LOOP_OVERRUN, "loop")
    assert "10 deadline misses in a row" in trip.detail


def test_isolated_misses_do_not_trip():
    wd, _ = make(loop_period_s=0.001, max_consecutive_misses=3)
    for i in range(100):
        t = i * 0.001
        wd.note_loop(t, t + (0.0015 if i % 3 else 0.0005))  # two misses, one on time
    assert wd.tripped is None and wd.deadline_misses == 66


# -- configuration -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stale_after_s": 0.0}, r"stale_after_s = 0.0: must be in \[0.0001, 10.0\] s"),
        ({"max_loss_rate": 1.5}, "max_loss_rate = 1.5"),
        ({"loss_window": 0}, "loss_window = 0"),
        ({"plc_timeout_s": float("nan")}, "plc_timeout_s = nan"),
        ({"loop_period_s": 0.01, "max_iteration_s": 0.005}, "max_iteration_s = 0.005"),
        ({"el3164_fault_flags": 256}, "el3164_fault_flags = 256"),
    ],
)
def test_config_validation_names_field_value_and_range(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WatchdogConfig(**kwargs)


def test_the_el3164_fast_path_agrees_with_the_full_flags():
    """The loop's per-sample shortcut says "clean" exactly when flags_from_counts (no toggle
    check) sets no flag: random counts near the range ends, NaN, every status bit."""
    from ccrobot.runtime.watchdog import _el3164_clean
    from ccrobot.sensing.el3164 import COUNTS_FULL_SCALE, flags_from_counts

    rng = np.random.default_rng(4)
    seen = {True: 0, False: 0}
    for k in range(3000):
        n = 1 + k % 3
        ends = rng.choice([0, 1000, COUNTS_FULL_SCALE - 2], (n, 8)) if k % 2 else 1000
        counts = rng.integers(-3, 4, (n, 8)) + ends
        counts = counts.astype(float if k % 5 == 0 else np.int32)
        if k % 5 == 0 and rng.random() < 0.5:
            counts[rng.integers(n), rng.integers(8)] = np.nan
        status = np.zeros((n, 8), dtype=np.uint16)
        if rng.random() < 0.5:
            status[rng.integers(n), rng.integers(8)] = np.uint16(1 << int(rng.integers(16)))
        clean = not np.any(flags_from_counts(counts, status, check_toggle=False))
        assert _el3164_clean(counts, status) == clean, (counts, status)
        seen[clean] += 1
    assert min(seen.values()) > 300  # both outcomes exercised
