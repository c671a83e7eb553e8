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


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_with_128_plus_its_number_and_a_complete_log(tmp_path, sig):
    log, stats = tmp_path / "run.h5", tmp_path / "stats.json"
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, "-m", "ccrobot", "run", "--backend", "sim", "--duration-s", "600",
         "--estimate", "shape", "--log", str(log), "--stats", str(stats)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # the log exists once the loop is about to start (it is opened before the loop)
        t0 = time.monotonic()
        while not any(tmp_path.glob("*run.h5*")) and time.monotonic() - t0 < 300:
            time.sleep(0.2)
            assert proc.poll() is None, proc.communicate()
        time.sleep(2.0)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + int(sig), (out, err)
    assert f"signal {int(sig)}" in err
    d = json.loads(stats.read_text())
    assert d["stop_signal"] == int(sig) and d["frames"] > 0
    rec = read_recording(log, kind="runtime_log")
    assert rec.meta["complete"] is True
