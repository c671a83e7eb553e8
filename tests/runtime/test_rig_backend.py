"""The hardware adapter (ADS + Net F/T -> Readings) on loopback: pyads' test server as the PLC,
the fake RDT server as the sensor; the loop's safe state reaches the PLC flag."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from ccrobot.runtime.estimate import Estimate, Estimator, TensionStage
from ccrobot.runtime.loop import run_loop
from ccrobot.runtime.netft import NetFTConfig
from ccrobot.runtime.rig import RigConfig
from ccrobot.runtime.rig_backend import RigBackend
from ccrobot.runtime.watchdog import WatchdogConfig
from ccrobot.sensing.el3164 import STATUS_ERROR
from ccrobot.twin.sensors import tension_calibration

pytest.importorskip("pyads")
from runtime.fake_netft import FakeRdtServer  # noqa: E402
from runtime.fake_plc import VARIABLES, FakePlc  # noqa: E402


class Passthrough(Estimator):
    def step(self, t, tension, reading=None):
        return Estimate(t, True, "", tension)


@pytest.fixture
def rig():
    with (
        FakePlc(buffer_length=32) as plc,
        FakeRdtServer(rate_hz=1000, counts=(10**6, 0, 0, 0, 0, 0)) as ft,
    ):
        cfg = RigConfig("loopback", ads=plc.config(),
                        netft=NetFTConfig("127.0.0.1", port=ft.address[1]))  # fmt: skip
        yield plc, ft, cfg


AFTER_TRIP_S = 0.1  # how long a run goes on in the safe state before the test ends it


def ends_after_the_trip():
    """(subscriber, stop) for ``run_loop``: the run ends ``AFTER_TRIP_S`` after its first
    safe-state event instead of at its duration (what follows in the safe state is not what
    these tests judge; the duration stays the bound on a loaded machine)."""
    tripped = []

    def note(est, stats):
        if not tripped and stats.safe_state_events:
            tripped.append(time.monotonic())

    return note, lambda: bool(tripped) and time.monotonic() - tripped[0] > AFTER_TRIP_S


def producer(plc, stop, error_from=None):
    """The PLC task: one sample per ms; the EL3164 error bit from sample ``error_from`` on."""
    while not stop.is_set():
        plc.write_samples(1)
        if error_from is not None and plc.written > error_from:
            v = plc.var(VARIABLES.gauge_status)
            s = np.frombuffer(v.value, dtype="<u2").copy()
            s[:] |= STATUS_ERROR
            v.write(s.astype("<u2").tobytes())
        time.sleep(0.001)


def test_one_reading_per_plc_sample_with_the_newest_wrench(rig):
    plc, ft, cfg = rig
    with RigBackend(cfg, subscribe=False) as b:
        time.sleep(0.05)
        plc.write_samples(12)
        readings = [b.read() for _ in range(12)]
    counts = np.array([r.frame.gauge_counts for r in readings])
    expected = np.array([FakePlc.sample_values(k)[0] for k in range(12)])
    np.testing.assert_array_equal(counts, expected)
    assert [r.new["gauges"] for r in readings] == [1] * 12
    assert readings[0].new["ft"] > 0 and readings[0].frame.wrench[0] == pytest.approx(1.0)
    t = [r.frame.time for r in readings]
    assert t == sorted(t) and all(r.plc_ok for r in readings)


def run_rig(cfg, plc, seconds, error_from=None, hang_at=None):
    stop = threading.Event()
    th = threading.Thread(target=producer, args=(plc, stop, error_from), daemon=True)
    cal = tension_calibration(0)[1]
    t_hang = []

    def hang(est, stats):
        if hang_at is not None and not t_hang and stats.frames >= hang_at:
            t_hang.append(time.monotonic())
            plc.handler.hang = True

    # a loaded test machine: only the faults under test may trip (a starved producer thread
    # or fake F/T server makes late samples, no fault of the links under test)
    wd = WatchdogConfig(max_consecutive_misses=100000, max_iteration_s=0.5, startup_grace_s=1.0,
                        stale_after_s=0.5, max_stall_s=10.0)  # fmt: skip
    note, tripped = ends_after_the_trip()
    th.start()
    try:
        with RigBackend(cfg, subscribe=False) as b:
            stats = run_loop(b, TensionStage(cal), Passthrough(), duration_s=seconds,
                             subscribers=(hang, note), watchdog=wd, stop=tripped)  # fmt: skip
    finally:
        stop.set()
        plc.handler.hang = False
        th.join(timeout=3)
    return stats, t_hang


def test_el3164_error_on_the_plc_raises_the_plc_safe_state_flag(rig):
    plc, ft, cfg = rig
    stats, _ = run_rig(cfg, plc, 1.5, error_from=150)  # a loaded machine: fewer samples/s
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "el3164_error" and ev["written"] is True
    assert plc.var(VARIABLES.safe_state).value == b"\x01"


# the test server's thread may still answer the request that hung after the client left
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_hanging_plc_is_detected_within_50_ms(rig):
    plc, ft, cfg = rig
    stats, t_hang = run_rig(cfg, plc, 0.8, hang_at=200)
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "plc_not_answering", stats.safe_state_events
    assert 0 <= ev["time_s"] - t_hang[0] <= 0.050


def run_rig_dropping(cfg, plc, seconds, drop_at):
    """The loop on the loopback rig; the PLC's ADS server goes away after ``drop_at``
    frames (the link dropped from the PLC's side). Returns (stats, drop time)."""
    stop = threading.Event()
    th = threading.Thread(target=producer, args=(plc, stop), daemon=True)
    t_drop = []

    def drop(est, stats):
        if not t_drop and stats.frames >= drop_at:
            stop.set()
            t_drop.append(plc.drop_link())

    # a loaded test machine: only the ADS link may trip (a starved producer thread is no
    # fault of the link: samples may be late, the link's answers are what is judged)
    wd = WatchdogConfig(max_consecutive_misses=100000, max_iteration_s=0.5, startup_grace_s=1.0,
                        stale_after_s=0.5, max_stall_s=10.0)  # fmt: skip
    note, tripped = ends_after_the_trip()
    th.start()
    try:
        with RigBackend(cfg, subscribe=False) as b:
            stats = run_loop(b, TensionStage(tension_calibration(0)[1]), Passthrough(),
                             duration_s=seconds, subscribers=(drop, note), watchdog=wd,
                             stop=tripped)  # fmt: skip
    finally:
        stop.set()
        th.join(timeout=3)
    return stats, t_drop


def test_a_dropped_ads_link_trips_within_50_ms():
    """The PLC's ADS connection goes away mid-run (its sockets shut down, no reconnect):
    the next block read fails within the ADS timeout (20 ms) and the loop trips
    ``plc_not_answering`` within 50 ms of the drop (measured 22-28 ms at load 10)."""
    with FakePlc(buffer_length=32) as plc:
        cfg = RigConfig("loopback", ads=plc.config())  # the ADS link only
        stats, t_drop = run_rig_dropping(cfg, plc, 1.5, drop_at=100)
    assert t_drop, f"the run ended after {stats.frames} frames, before the drop"
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "plc_not_answering", stats.safe_state_events
    assert 0 <= ev["time_s"] - t_drop[0] <= 0.050, (ev, t_drop)  # s
    assert ev["written"] is False  # the link is gone: the flag cannot reach the PLC


def test_the_rig_rehearses_an_ads_disconnect_and_trips_within_50_ms():
    """``--fault ads_disconnect@T`` on a rig: the host closes its ADS link T s after the first
    read; the next PLC request fails, the loop trips plc_not_answering within 50 ms of the
    injection, paired with it in the safe-state event; the flag cannot reach the PLC."""
    stop = threading.Event()
    wd = WatchdogConfig(max_consecutive_misses=100000, max_iteration_s=0.5, startup_grace_s=1.0,
                        stale_after_s=0.5, max_stall_s=10.0)  # fmt: skip
    with FakePlc(buffer_length=32) as plc:
        th = threading.Thread(target=producer, args=(plc, stop), daemon=True)
        th.start()
        try:
            cfg = RigConfig("loopback", ads=plc.config())
            note, tripped = ends_after_the_trip()
            with RigBackend(cfg, subscribe=False, disconnect_at_s=0.4) as b:
                stats = run_loop(b, TensionStage(tension_calibration(0)[1]), Passthrough(),
                                 duration_s=1.2, watchdog=wd, subscribers=(note,),
                                 stop=tripped)  # fmt: skip
        finally:
            stop.set()
            th.join(timeout=3)
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "plc_not_answering" and ev["injected"] == "ads_disconnect", ev
    assert 0 <= ev["detected_after_ms"] <= 50.0 and ev["written"] is False
    assert "ADS link dropped" in ev["detail"]


def test_a_rig_rehearses_only_the_ads_disconnect():
    from ccrobot.runtime.session import RunOptions

    with pytest.raises(ValueError, match="a rig rehearses only ads_disconnect@T"):
        RunOptions(backend="rig", rig_file="rig.toml", faults=("nan_wrench@1",))
    RunOptions(backend="rig", rig_file="rig.toml", faults=("ads_disconnect@1.5",))
    with pytest.raises(ValueError, match="on a rig with \\[ads\\]"):
        RigBackend(RigConfig("ft only", netft=NetFTConfig("127.0.0.1")), disconnect_at_s=1.0)
