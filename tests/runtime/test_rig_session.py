"""``ccrobot run --rig``: the rig file's robot, calibration and ``[watchdog]`` reach the loop.
A Net F/T-only rig on loopback (the fake RDT server) with non-default stale-data thresholds:
a stall shorter than the rig's threshold must not trip (it would at the default 30 ms), a
longer one trips with the rig's threshold in its detail."""

from __future__ import annotations

import threading
import time
from importlib import resources

import pytest

from ccrobot.runtime.log import read_log
from ccrobot.runtime.session import RunOptions, run_session, watchdog_for
from ccrobot.runtime.watchdog import WatchdogConfig
from ccrobot.sensing import save_calibration
from ccrobot.twin.sensors import tension_calibration
from runtime.fake_netft import FakeRdtServer


def write_rig(tmp_path, port, stale_after_ms):
    (tmp_path / "cal").mkdir(exist_ok=True)
    save_calibration(tension_calibration(0)[1], tmp_path / "cal" / "unit-0.json")
    (tmp_path / "robots").mkdir(exist_ok=True)
    text = resources.files("ccrobot.robot").joinpath("presets/single.toml").read_text()
    text = text.replace('name = "single"', 'name = "bench-single"', 1)
    (tmp_path / "robots" / "bench.toml").write_text(text)
    rig = tmp_path / "rig.toml"
    rig.write_text(f"""
name = "loopback-ft"
robot = "robots/bench.toml"
calibration = "cal/unit-0.json"

[netft]
host = "127.0.0.1"
port = {port}
counts_per_N = 1000000
counts_per_Nm = 1000000

[watchdog]
stale_after_ms = {stale_after_ms}
max_iteration_ms = 500          # a loaded test machine: only stale data may trip here
max_consecutive_misses = 100000
""")
    return rig


def run_with_stall(tmp_path, stale_after_ms, stall_s, log_name, end_after_trip=False):
    """A rig session of 1.8 s with an F/T stall of ``stall_s`` 0.8 s into the stream; with
    ``end_after_trip`` the session ends 0.1 s after its first safe-state event (what
    follows in the safe state is not judged)."""
    stop = threading.Event()
    tripped = []

    def note(est, stats):
        if end_after_trip and stats.safe_state_events:
            if not tripped:
                tripped.append(time.monotonic())
            elif time.monotonic() - tripped[0] > 0.1:
                stop.set()

    with FakeRdtServer(rate_hz=1000, counts=(10**6, 0, 0, 0, 0, 0)) as ft:
        rig = write_rig(tmp_path, ft.address[1], stale_after_ms)
        t_stall = []

        def stall_later():
            while not ft.streaming:
                time.sleep(0.005)
            time.sleep(0.8)  # past the startup grace
            t_stall.append(time.monotonic())
            ft.stall(stall_s)

        th = threading.Thread(target=stall_later, daemon=True)
        th.start()
        log = tmp_path / log_name
        stats = run_session(RunOptions(backend="rig", rig_file=str(rig), duration_s=1.8,
                                       log=str(log), estimate="shape"),
                            stop=stop, sinks=(note,))  # fmt: skip
        th.join(timeout=5)
    return stats, t_stall, read_log(log)


def test_the_rig_files_watchdog_robot_and_calibration_reach_the_loop(tmp_path):
    # 80 ms without F/T samples: over the default 30 ms, under this rig's 150 ms
    stats, t_stall, rec = run_with_stall(tmp_path, 150, 0.080, "short.h5")
    assert t_stall, "the stall was never injected"
    assert stats.safe_state_events == [], stats.safe_state_events
    assert stats.rates_hz["ft"] > 500  # the stream ran
    assert rec.meta["robot"] == "bench-single" and rec.meta["rig"] == "loopback-ft"
    assert rec.meta["calibration"].endswith("unit-0.json")
    # 250 ms: over the rig's threshold; its detail names the rig's 150 ms
    stats, t_stall, rec = run_with_stall(tmp_path, 150, 0.250, "long.h5", end_after_trip=True)
    ev = stats.safe_state_events[0]
    assert ev["reason"] == "stale_data" and ev["source"] == "ft"
    assert "> 150.0 ms" in ev["detail"], ev
    # not before the rig's threshold, counted from the last F/T sample the loop received
    # (logged, the loop's clock): the stall's injection follows it by up to a period
    t_ft = rec.streams["ft"].time
    last = t_ft[t_ft < ev["time_s"]][-1]
    assert t_stall[0] - 0.010 <= last <= t_stall[0] + 0.010  # s: the stall's last sample
    assert ev["time_s"] - last >= 0.150  # s


def test_watchdog_for_prefers_the_options_then_the_rig_file(tmp_path):
    class FakeRig:
        watchdog = WatchdogConfig(stale_after_s=0.077)

    class B:
        rig = FakeRig()

    assert watchdog_for(RunOptions(backend="sim"), B()).stale_after_s == pytest.approx(0.077)
    own = WatchdogConfig(stale_after_s=0.011)
    assert watchdog_for(RunOptions(backend="sim", watchdog=own), B()) is own
    assert watchdog_for(RunOptions(backend="sim"), object()) is None


def test_a_rig_without_a_calibration_is_a_clear_error(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text('[netft]\nhost = "127.0.0.1"\n')
    with pytest.raises(ValueError, match=r"rig.toml: no tension calibration: add `calibration"):
        run_session(RunOptions(backend="rig", rig_file=str(rig), duration_s=0.1))
