"""Crash-safe runtime logs: a writer killed with SIGKILL leaves a file that reads back up to its
last flush, marked incomplete, identical to a clean run's first rows; complete logs are
ordinary session files; replay reads both."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccrobot.frames import read_recording
from ccrobot.runtime.log import SessionLog, partial_path_of, read_log
from ccrobot.runtime.replay import ReplayBackend
from ccrobot.runtime.session import RunOptions, run_session
from ccrobot.runtime.watchdog import WatchdogConfig

HERE = Path(__file__).parent


def test_append_flush_close_is_a_complete_session_file(tmp_path):
    path = tmp_path / "log.h5"
    log = SessionLog(path, {"backend": "test"}, flush_period_s=10.0)
    for k in range(5):
        t = k * 1e-3
        log.append("gauges", t, counts=np.full(8, k), status=np.zeros(8), tension=np.ones(8),
                   known_state=True)  # fmt: skip
        assert not log.append(
            "gauges",
            t,
            counts=np.zeros(8),
            status=np.zeros(8),
            tension=np.ones(8),
            known_state=True,
        )  # same stamp: skipped
    log.event({"reason": "stale_data", "source": "ft", "time_s": 0.004, "detail": "x"})
    log.close({"stats": {"frames": 5}})
    rec = read_recording(path, kind="runtime_log")  # the common loader, unchanged
    assert rec.meta["complete"] is True and rec.meta["stats"] == {"frames": 5}
    assert rec.meta["safe_state_events"][0]["reason"] == "stale_data"
    np.testing.assert_array_equal(rec["gauges"]["counts"][:, 0], np.arange(5))
    assert read_log(path).meta["complete"] is True


@pytest.fixture(scope="module")
def killed_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("kill") / "killed.h5"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent), *sys.path])}
    proc = subprocess.Popen([sys.executable, str(HERE / "log_writer.py"), str(path)],
                            stdout=subprocess.PIPE, text=True, env=env)  # fmt: skip
    reported = []
    try:
        for line in proc.stdout:
            if line.startswith("flushed"):
                reported.append(tuple(int(x) for x in line.split()[1:]))
            if len(reported) >= 4 and reported[-1][0] > 1500:  # past the tare, estimating
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not path.exists()  # the log is renamed to its name only once complete
    return partial_path_of(path), reported


def test_a_killed_writer_leaves_a_log_readable_to_its_last_flush(killed_log):
    path, reported = killed_log
    rec = read_log(path)
    assert rec.kind == "runtime_log" and rec.meta["complete"] is False
    n_gauges, n_ft = reported[-1]
    # nothing flushed is lost (the writer may have flushed once more before the kill)
    assert rec["gauges"].time.size >= n_gauges and rec["ft"].time.size >= n_ft
    assert np.all(np.diff(rec["gauges"].time) > 0)
    # the plain loader refuses it by its explicit mark (complete = False) and names the fix
    with pytest.raises(ValueError, match="no completion mark .*is False.*ccrobot recover"):
        read_recording(path)


def test_a_killed_runs_log_is_recovered_by_the_command_its_error_names(killed_log, tmp_path):
    from ccrobot.cli import main

    path, _ = killed_log
    fixed = tmp_path / "fixed.h5"
    assert main(["recover", str(path), "-o", str(fixed)]) == 0
    rec, killed = read_recording(fixed, kind="runtime_log"), read_log(path)
    assert rec.meta["complete"] is True and rec.meta["recovered_from"] == str(path)
    for name in ("counts", "tension"):
        np.testing.assert_array_equal(rec["gauges"][name], killed["gauges"][name])
    assert main(["recover", str(path), "-o", str(fixed)]) == 2  # exists: --force
    assert main(["recover", str(fixed), "-o", str(tmp_path / "again.h5")]) == 2  # complete


def test_a_new_log_keeps_the_old_one_until_it_is_complete_and_refuses_a_partial(tmp_path):
    path = tmp_path / "log.h5"

    def write(n, **kw):
        log = SessionLog(path, {"backend": "test"}, flush_period_s=10.0, **kw)
        for k in range(n):
            log.append("gauges", k * 1e-3, counts=np.full(8, k), status=np.zeros(8),
                       tension=np.ones(8), known_state=True)  # fmt: skip
        return log

    write(3).close()
    log = write(7)
    log.flush()
    assert read_recording(path)["gauges"].time.size == 3  # the old log, whole, meanwhile
    log.close()
    assert read_recording(path)["gauges"].time.size == 7
    assert not partial_path_of(path).exists()
    left = write(2)  # a run killed here would leave log.h5.partial: keep a copy of it
    left.flush()
    shutil.copy(left.partial_path, tmp_path / "killed")
    left.close()
    shutil.copy(tmp_path / "killed", partial_path_of(path))
    with pytest.raises(FileExistsError, match="ccrobot recover .*log.h5.partial"):
        SessionLog(path, {"backend": "test"})
    write(4, replace_partial=True).close()  # --force
    assert read_recording(path)["gauges"].time.size == 4


def test_killed_rows_equal_a_clean_runs_rows(killed_log, tmp_path):
    path, _ = killed_log
    killed = read_log(path)
    n = killed["gauges"].time.size
    clean_path = tmp_path / "clean.h5"
    run_session(RunOptions(backend="sim", realtime=False, log=str(clean_path), estimate="shape",
                           duration_s=(n + 5) * 1e-3))  # fmt: skip
    clean = read_recording(clean_path)
    for name in ("counts", "status", "tension", "known_state"):
        np.testing.assert_array_equal(killed["gauges"][name], clean["gauges"][name][:n])


def test_replay_reads_an_incomplete_log_and_reproduces_its_tensions(killed_log, tmp_path):
    path, _ = killed_log
    b = ReplayBackend(path)
    assert b.complete is False and len(b) == read_log(path)["gauges"].time.size
    out = tmp_path / "replayed.h5"
    stats = run_session(RunOptions(backend="replay", replay_file=str(path), log=str(out),
                                   estimate="shape"))  # fmt: skip
    assert stats.frames == len(b) and stats.safe_state_events == []
    a, r = read_log(path)["gauges"], read_recording(out)["gauges"]
    # same counts, same calibration and tare: the same tensions, bit for bit
    np.testing.assert_array_equal(a["tension"], r["tension"])


def test_replay_of_a_twin_session_at_recorded_speed_multiple(tmp_path):
    from ccrobot.twin import run_protocol, write_session

    path = write_session(run_protocol("A-0g", quick=True), tmp_path / "twin.h5")
    b = ReplayBackend(path, speed=2.0)  # twice the recorded speed, paced on the host clock
    assert b.complete and b.robot == "single"
    # This test is about pacing and completeness. At twice the recorded 1 kHz the loop period is
    # 0.5 ms, about the loop's own p99 work on this 2-core VM, so a short host stall gives ten
    # deadline misses in a row; the host-overrun trip has its own fault-injection test
    # (test_loop.py), so here it is turned off and every other watchdog stays at its default.
    no_overrun = WatchdogConfig(max_consecutive_misses=1_000_000)
    stats = run_session(
        RunOptions(
            backend="replay",
            replay_file=str(path),
            speed=2.0,
            watchdog=no_overrun,
            estimate="shape",
        )
    )
    assert stats.frames == len(b) and stats.safe_state_events == []
    assert stats.estimates_valid > 0.5 * stats.frames
    assert stats.sim_time_s / stats.duration_s == pytest.approx(2.0, rel=0.1)
