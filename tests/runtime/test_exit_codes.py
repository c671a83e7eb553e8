"""``ccrobot run`` exit codes (docs/files-and-errors.md): 0 done, 4 safe state, 5 no valid
estimate, 130 / 143 a signal ended it (log and statistics still written)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ccrobot.cli import EXIT_NO_ESTIMATE, EXIT_OK, EXIT_SAFE_STATE, main
from ccrobot.cli.run import exit_code_of_run
from ccrobot.frames import read_recording

EVENT = {
    "reason": "stale_data",
    "source": "ft",
    "time_s": 1.531,
    "detail": "31 ms",
    "written": True,
}


@pytest.mark.parametrize(
    ("stats", "code"),
    [
        ({"safe_state_events": [], "estimates_valid": 10, "estimates_invalid": 0}, EXIT_OK),
        ({"safe_state_events": [EVENT], "estimates_valid": 10, "estimates_invalid": 5}, 4),
        ({"safe_state_events": [], "estimates_valid": 0, "estimates_invalid": 9}, 5),
        # a safe state comes before "no valid estimate", a signal before both
        ({"safe_state_events": [EVENT], "estimates_valid": 0, "estimates_invalid": 9}, 4),
        (
            {
                "safe_state_events": [EVENT],
                "estimates_valid": 0,
                "estimates_invalid": 0,
                "stop_signal": int(signal.SIGINT),
            },
            130,
        ),  # fmt: skip
        (
            {
                "safe_state_events": [],
                "estimates_valid": 3,
                "estimates_invalid": 0,
                "stop_signal": int(signal.SIGTERM),
            },
            143,
        ),  # fmt: skip
    ],
)
def test_exit_code_of_a_run_from_its_stats(stats, code):
    got, why = exit_code_of_run(stats)
    assert got == code
    assert (why == "") == (code == 0)
    if code == 4:
        assert "stale_data" in why and "1.531 s" in why


def test_constants_are_the_documented_ones():
    assert (EXIT_SAFE_STATE, EXIT_NO_ESTIMATE) == (4, 5)
    doc = open(os.path.join(os.path.dirname(__file__), "../../docs/files-and-errors.md")).read()
    for code in ("| 4 |", "| 5 |", "| 130 |", "| 143 |"):
        assert code in doc, code


def test_a_run_shorter_than_the_tare_exits_5(tmp_path, capsys):
    stats = tmp_path / "s.json"
    code = main(["run", "--backend", "sim", "--fast", "--duration-s", "0.3", "--estimate",
                 "shape", "--stats", str(stats)])  # fmt: skip
    assert code == EXIT_NO_ESTIMATE
    d = json.loads(stats.read_text())
    assert d["estimates_valid"] == 0 and d["safe_state_events"] == []
    assert "no valid estimate" in capsys.readouterr().err


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a running process so far [s] (Linux /proc)."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and wait4: Linux")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_with_128_plus_its_number_and_a_complete_log(tmp_path, sig):
    """A signal ends the run with 128 + its number and a complete log, and the process is
    gone within 1 s, having spent at most 0.2 s of CPU after the signal: the run's shutdown
    (log and statistics) and an exit that skips the final cycle collection
    (``ccrobot.cli.entry``). On the 2-core machine: 0.07 s of CPU and 0.06 s at load 1.7,
    0.14 s and 1.2-1.3 s at load 10; with that collection 0.24 s at load 1.7, 0.66-0.98 s of
    CPU and 4-10 s at load 10. The wall-clock bound is 1 s times the load average per core
    when that is above 1 (a shared machine)."""
    log, stats = tmp_path / "run.h5", tmp_path / "stats.json"
    env = dict(os.environ)
    with open(tmp_path / "out.txt", "w") as out, open(tmp_path / "err.txt", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "ccrobot", "run", "--backend", "sim", "--duration-s", "600",
             "--estimate", "shape", "--log", str(log), "--stats", str(stats)],
            env=env, stdout=out, stderr=err,
        )  # fmt: skip
    status = None
    try:
        # the log exists once the loop is about to start (it is opened before the loop)
        t0 = time.monotonic()
        while not any(tmp_path.glob("*run.h5*")) and time.monotonic() - t0 < 300:
            time.sleep(0.2)
            assert proc.poll() is None, (tmp_path / "err.txt").read_text()
        time.sleep(2.0)
        cpu_before = _cpu_s(proc.pid)
        bound_s = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
        t_signal = time.monotonic()
        proc.send_signal(sig)
        while time.monotonic() - t_signal < 120:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            time.sleep(0.005)
        exit_s = time.monotonic() - t_signal
    finally:
        if status is None:
            proc.kill()
            proc.wait()
    assert status is not None, "the run did not end within 120 s of the signal"
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = (tmp_path / "err.txt").read_text()
    assert proc.returncode == 128 + int(sig), err
    assert f"signal {int(sig)}" in err
    cpu_after = usage.ru_utime + usage.ru_stime - cpu_before
    assert cpu_after <= 0.2, cpu_after  # [s]
    assert exit_s <= bound_s, (exit_s, bound_s)  # [s]
    d = json.loads(stats.read_text())
    assert d["stop_signal"] == int(sig) and d["frames"] > 0
    rec = read_recording(log, kind="runtime_log")
    assert rec.meta["complete"] is True
