"""Without the ``interop`` extra: ccrobot imports, and each command that needs it says so in
one line with exit code 6 before any work (runs with or without the extra installed: the
modules are hidden in a child process)."""

from __future__ import annotations

import json
import subprocess
import sys

HIDE = "import sys\nfor m in ('mcap', 'mcap_ros2', 'rosbags', 'foxglove'): sys.modules[m] = None\n"


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", HIDE + code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip


def test_importing_ccrobot_does_not_import_the_extra():
    r = _run(
        "import ccrobot.cli, ccrobot.interop, ccrobot.runtime\n"
        "loaded = [m for m in ('mcap', 'rosbags', 'foxglove') if sys.modules.get(m) is not None]\n"
        "assert not loaded, loaded\n"
    )
    assert r.returncode == 0, r.stderr


def test_each_command_names_the_missing_extra(tmp_path):
    session = tmp_path / "s.h5"
    session.write_bytes(b"")
    csv = tmp_path / "a.csv"
    csv.write_text("t\n0\n")
    commands = [
        ["export", str(session), "-o", str(tmp_path / "a.mcap")],
        ["import", str(tmp_path / "a.mcap"), "-o", str(tmp_path / "b.h5")],
        ["run", "--backend", "sim", "--foxglove", "--duration-s", "0.01"],
    ]
    # the commands one after another in one child (its start and imports once): each one's
    # exit code and what it wrote on stderr
    r = _run(
        "import contextlib, io, json\n"
        "from ccrobot.cli import main\n"
        "out = []\n"
        f"for argv in {commands!r}:\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err):\n"
        "        code = main(argv)\n"
        "    out.append((code, err.getvalue()))\n"
        "print(json.dumps(out))\n"
    )
    assert r.returncode == 0, r.stderr
    for argv, (code, stderr) in zip(commands, json.loads(r.stdout.splitlines()[-1]), strict=True):
        assert code == 6, (argv, code, stderr)
        # (the first-run notice of a cold kernel cache may stand before it)
        lines = [x for x in stderr.strip().splitlines() if not x.startswith("ccrobot: compiling")]
        assert len(lines) == 1 and "pip install 'ccrobot[interop]'" in lines[0], stderr
        assert lines[0].startswith(f"ccrobot {argv[0]}: missing extra:")
    assert not (tmp_path / "a.mcap").exists() and not (tmp_path / "b.h5").exists()


def test_the_code_is_the_documented_one():
    from pathlib import Path

    from ccrobot.cli import EXIT_MISSING_EXTRA

    docs = Path(__file__).resolve().parents[2] / "docs"
    assert EXIT_MISSING_EXTRA == 6
    assert "| 6 | an optional extra" in (docs / "files-and-errors.md").read_text()
    assert "exit with code 6" in (docs / "cli.md").read_text()
