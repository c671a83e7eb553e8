"""Without the ``interop`` extra: ccrobot imports, and each command that needs it says so in
one line with exit code 6 before any work (runs with or without the extra installed: the
modules are hidden in one child process, which reports both checks)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HIDE = "import sys\nfor m in ('mcap', 'mcap_ros2', 'rosbags', 'foxglove'): sys.modules[m] = None\n"


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", HIDE + code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip


@pytest.fixture(scope="module")
def child(tmp_path_factory):
    """One child process with the extra hidden (its start and ccrobot's imports once): which
    extra modules importing ccrobot loaded, then the commands that need the extra one after
    another (main() each), each one's exit code and what it wrote on stderr."""
    tmp = tmp_path_factory.mktemp("no-extra")
    session = tmp / "s.h5"
    session.write_bytes(b"")
    csv = tmp / "a.csv"
    csv.write_text("t\n0\n")
    commands = [
        ["export", str(session), "-o", str(tmp / "a.mcap")],
        ["import", str(tmp / "a.mcap"), "-o", str(tmp / "b.h5")],
        ["run", "--backend", "sim", "--foxglove", "--duration-s", "0.01"],
    ]
    r = _run(
        "import contextlib, io, json\n"
        "import ccrobot.cli, ccrobot.interop, ccrobot.runtime\n"
        "loaded = [m for m in ('mcap', 'rosbags', 'foxglove') if sys.modules.get(m) is not None]\n"
        "from ccrobot.cli import main\n"
        "out = []\n"
        f"for argv in {commands!r}:\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err):\n"
        "        code = main(argv)\n"
        "    out.append((code, err.getvalue()))\n"
        "print(json.dumps({'loaded': loaded, 'commands': out}))\n"
    )
    assert r.returncode == 0, r.stderr
    return tmp, commands, json.loads(r.stdout.splitlines()[-1])


def test_importing_ccrobot_does_not_import_the_extra(child):
    _, _, report = child
    assert report["loaded"] == [], report["loaded"]


def test_each_command_names_the_missing_extra(child):
    tmp, commands, report = child
    for argv, (code, stderr) in zip(commands, report["commands"], strict=True):
        assert code == 6, (argv, code, stderr)
        # (the first-run notice of a cold kernel cache may stand before it)
        lines = [x for x in stderr.strip().splitlines() if not x.startswith("ccrobot: compiling")]
        assert len(lines) == 1 and "pip install 'ccrobot[interop]'" in lines[0], stderr
        assert lines[0].startswith(f"ccrobot {argv[0]}: missing extra:")
    assert not (tmp / "a.mcap").exists() and not (tmp / "b.h5").exists()


def test_the_code_is_the_documented_one():
    from pathlib import Path

    from ccrobot.cli import EXIT_MISSING_EXTRA

    docs = Path(__file__).resolve().parents[2] / "docs"
    assert EXIT_MISSING_EXTRA == 6
    assert "| 6 | an optional extra" in (docs / "files-and-errors.md").read_text()
    assert "exit with code 6" in (docs / "cli.md").read_text()
