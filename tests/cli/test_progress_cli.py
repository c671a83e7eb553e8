"""The CLI's first-run notice, --quiet and --json (docs/cli.md), and its papercuts: every flag
has a help text, --version, a --plot folder that does not exist."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ccrobot
import ccrobot.cli
from ccrobot import _numba_cache
from ccrobot.cli import build_parser, main

NOTICE = "compiling kernels, first run only"
PACKAGE = Path(ccrobot.__file__).parent


def _run(args, cache_base):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_base), CCROBOT_NUMBA_CACHE_PRUNE="0")
    return subprocess.run(
        [sys.executable, "-m", "ccrobot", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


def test_first_run_notice_on_a_cold_cache_and_not_on_a_warm_one(tmp_path):
    """A fresh process on an empty cache folder prints the notice once, on stderr; with a
    compiled kernel's index file in the solver kernels' keyed folder it does not. (The command
    fails on its robot before any kernel compiles: cheap, and the notice comes first.)"""
    cold = _run(["solve", "--robot", "no-such-robot", "--tension", "C1=1"], tmp_path)
    assert cold.returncode == 2
    assert cold.stderr.count(NOTICE) == 1 and NOTICE not in cold.stdout
    assert cold.stderr.splitlines()[0].startswith(f"ccrobot: {NOTICE}, about ")
    kernel = _numba_cache.kernel_folder(tmp_path, PACKAGE) / "k-1.py311.nbi"
    kernel.parent.mkdir(parents=True, exist_ok=True)  # the cold run may have made it
    kernel.write_bytes(b"")
    warm = _run(["solve", "--robot", "no-such-robot", "--tension", "C1=1"], tmp_path)
    assert warm.returncode == 2 and NOTICE not in warm.stderr
    quiet = _run(["solve", "--robot", "no-such-robot", "--quiet"], tmp_path / "other")
    assert NOTICE not in quiet.stderr  # cold again (another base), but quiet


def test_is_cold_looks_for_an_index_file(tmp_path):
    assert _numba_cache.is_cold(tmp_path / "missing") and _numba_cache.is_cold(tmp_path)
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "b" / "f.nbc").write_bytes(b"")
    assert _numba_cache.is_cold(tmp_path)  # data without its index: not a usable kernel
    (tmp_path / "a" / "b" / "f.nbi").write_bytes(b"")
    assert not _numba_cache.is_cold(tmp_path)


SIMULATE = ["calibrate", "simulate", "--sessions", "2", "--duration-s", "4", "--rate-Hz", "100"]


@pytest.fixture
def cold(monkeypatch):
    monkeypatch.setattr(ccrobot.cli, "_kernels_cold", lambda: True)


def test_quiet_prints_no_progress_and_no_notice(tmp_path, capsys, cold):
    assert main([*SIMULATE, "-o", str(tmp_path / "s"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "wrote" in out


def test_text_mode_prints_the_notice_and_the_progress(tmp_path, capsys, cold):
    assert main([*SIMULATE, "-o", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"ccrobot: {NOTICE}")
    assert err[-1].startswith("calibrate simulate: done in ")


def test_json_mode_prints_one_object_per_line(tmp_path, capsys, cold):
    assert main([*SIMULATE, "-o", str(tmp_path / "s"), "--json"]) == 0
    objs = [json.loads(line) for line in capsys.readouterr().err.splitlines()]
    assert objs[0]["event"] == "notice" and objs[0]["kind"] == "compile"
    assert objs[-1] == {
        **objs[-1],
        "event": "done",
        "task": "calibrate simulate",
        "done": 2,
        "total": 2,
        "unit": "sessions",
    }
    assert all(o["event"] == "progress" for o in objs[1:-1]) and len(objs) >= 3


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out == f"ccrobot {ccrobot.__version__}\n"


def _leaves(parser, name="ccrobot"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, child in action.choices.items():
                yield from _leaves(child, f"{name} {sub}")
    yield name, parser


def test_every_flag_and_argument_has_help():
    missing = [
        f"{name} {a.option_strings or a.dest}"
        for name, p in _leaves(build_parser())
        for a in p._actions
        if a.help is None and not isinstance(a, argparse._SubParsersAction)
    ]
    assert missing == []


def test_every_command_takes_quiet_and_json():
    for name, p in _leaves(build_parser()):
        if "func" in p._defaults:
            assert {"--quiet", "--json"} <= set(p._option_string_actions), name


def test_plot_into_a_missing_folder_creates_it_and_says_so(tmp_path, capsys):
    png = tmp_path / "new" / "deeper" / "shape.png"
    assert main(["solve", "--tension", "C1=2", "--plot", str(png)]) == 0
    out, err = capsys.readouterr()
    assert png.is_file() and f"created the folder '{png.parent}'" in err
    assert main(["solve", "--tension", "C1=2", "--plot", str(png), "--force"]) == 0
    assert "created" not in capsys.readouterr().err  # it exists now: nothing to say
