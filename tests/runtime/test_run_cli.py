"""``ccrobot run`` (cli/run.py): flags, stats.json keys, logs that replay reads."""

from __future__ import annotations

import argparse
import json

import pytest

from ccrobot.cli.run import add_run_parser
from ccrobot.frames import read_recording

KEYS = ("rate_hz", "latency_p50_ms", "latency_p99_ms", "deadline_misses", "frames",
        "frames_dropped", "safe_state_events")  # fmt: skip


def run(*argv):
    p = argparse.ArgumentParser(prog="ccrobot")
    add_run_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["run", *argv])
    return args.func(args)


def test_sim_then_replay_with_stats_and_log(tmp_path, capsys):
    log, stats = tmp_path / "run.h5", tmp_path / "stats.json"
    assert run("--backend", "sim", "--fast", "--duration-s", "1.5", "--estimate", "shape", "--log", str(log),
               "--stats", str(stats)) == 0  # fmt: skip
    d = json.loads(stats.read_text())
    assert all(k in d for k in KEYS)
    assert d["frames"] == 1500 and d["safe_state_events"] == [] and d["frames_dropped"] == 0
    rec = read_recording(log, kind="runtime_log")
    assert rec.meta["complete"] is True and rec["gauges"].time.size == 1500
    assert "1500 frames" in capsys.readouterr().out
    stats2 = tmp_path / "replay.json"
    assert run("--backend", "replay", str(log), "--estimate", "shape", "--stats", str(stats2)) == 0
    assert json.loads(stats2.read_text())["frames"] == 1500


def test_bad_flag_combinations():
    with pytest.raises(ValueError, match="needs FILE"):
        run("--backend", "replay")
    with pytest.raises(ValueError, match="not both"):
        run("--rig", "rig.toml", "--backend", "sim")


def test_a_refused_rt_priority_is_said_not_only_logged(tmp_path, capsys, monkeypatch):
    """The OS may refuse SCHED_FIFO (no CAP_SYS_NICE): the run goes on with normal scheduling,
    says so on stderr and records it in stats.json; a granted one prints no warning."""
    import ccrobot.runtime.session as session

    refused = "normal scheduling (SCHED_FIFO refused: [Errno 1] Operation not permitted)"
    monkeypatch.setattr(session, "set_realtime_priority", lambda p: refused)
    stats = tmp_path / "stats.json"
    assert run("--backend", "sim", "--fast", "--duration-s", "1.5", "--estimate", "shape",
               "--rt-priority", "10", "--stats", str(stats)) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "warning: --rt-priority 10: ran with normal scheduling (SCHED_FIFO refused" in err
    assert json.loads(stats.read_text())["scheduling"] == refused
    monkeypatch.setattr(session, "set_realtime_priority", lambda p: f"SCHED_FIFO priority {p}")
    assert run("--backend", "sim", "--fast", "--duration-s", "1.5", "--estimate", "shape",
               "--rt-priority", "10", "--stats", str(stats), "--force") == 0  # fmt: skip
    assert "warning" not in capsys.readouterr().err
    assert json.loads(stats.read_text())["scheduling"] == "SCHED_FIFO priority 10"


def test_a_live_run_asks_for_sched_fifo_by_default_and_an_offline_one_does_not(monkeypatch,
                                                                              capsys):  # fmt: skip
    """Beside busy processes the live loop waits for a CPU, not for its own work: ccrobot run
    asks for SCHED_FIFO (DEFAULT_RT_PRIORITY) when the run is live; offline it never does;
    --rt-priority 0 turns it off; a refused default is recorded, not warned about."""
    import ccrobot.runtime.session as session

    asked = []

    def fake(p):
        asked.append(p)
        return "normal scheduling (SCHED_FIFO refused: test)" if p else "normal scheduling"

    monkeypatch.setattr(session, "set_realtime_priority", fake)
    assert run("--backend", "sim", "--duration-s", "0.2", "--estimate", "shape") in (0, 5)
    assert run("--backend", "sim", "--fast", "--duration-s", "0.2", "--estimate", "shape") in (0, 5)
    assert run("--backend", "sim", "--duration-s", "0.2", "--estimate", "shape",
               "--rt-priority", "0") in (0, 5)  # fmt: skip
    assert asked == [session.DEFAULT_RT_PRIORITY, 0, 0] and session.DEFAULT_RT_PRIORITY == 10
    assert "warning" not in capsys.readouterr().err
