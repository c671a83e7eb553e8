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
