"""ccrobot.files: atomic writes (temporary file in the folder, fsync, rename), the output
guard (existing outputs need force, an input is never an output) and the input-file check."""

import errno
import os
import stat
import subprocess
import sys
import textwrap
import time

import pytest

from ccrobot.files import (
    OutputExistsError,
    WriteError,
    _host,
    atomic_path,
    atomic_write,
    check_output_folder,
    check_outputs,
    check_regular_file,
    stale_temporary_files,
    write_text,
)


def test_write_replaces_only_on_success(tmp_path):
    p = write_text(tmp_path / "a.txt", "old\n")
    with pytest.raises(RuntimeError), atomic_write(p) as f:
        f.write("half of the new content")
        raise RuntimeError("interrupted")
    assert p.read_text() == "old\n"  # the previous good file survives
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]  # no temporary file left
    write_text(p, "new\n")
    assert p.read_text() == "new\n"


def test_write_is_fsynced_before_rename(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(
        os, "replace", lambda a, b: (calls.append("replace"), real_replace(a, b))[1]
    )
    write_text(tmp_path / "a.txt", "x")
    assert "replace" in calls and calls.index("fsync") < calls.index("replace")


def test_full_disk_raises_write_error_naming_the_target(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    target = tmp_path / "out.json"
    with pytest.raises(WriteError, match=r"cannot write '.*out\.json': No space left") as e:
        write_text(target, "{}")
    assert e.value.errno == errno.ENOSPC and e.value.filename == str(target)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "where, reason",
    [
        (lambda tmp: tmp / "file.txt" / "x.png", "is a file, not a folder"),
        (lambda tmp: tmp, "it is a folder, not a file"),
        (lambda tmp: "/proc/ccrobot-nowhere/x.png", "cannot write"),
    ],
)
def test_unwritable_places(tmp_path, where, reason):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(WriteError, match=reason):
        write_text(where(tmp_path), "data")


def test_killed_writer_leaves_the_previous_file(tmp_path):
    target = tmp_path / "big.txt"
    target.write_text("previous good content\n")
    code = textwrap.dedent(f"""
        import os, signal
        from ccrobot.files import atomic_write
        with atomic_write({str(target)!r}) as f:
            f.write("partial " * 1000)
            f.flush()
            os.kill(os.getpid(), signal.SIGKILL)  # killed mid-write
    """)
    r = subprocess.run([sys.executable, "-c", code], env=dict(os.environ), timeout=60)
    assert r.returncode == -9
    assert target.read_text() == "previous good content\n"
    # the leftover is named so a user can tell it, and the next write of the target removes
    # it once its process is gone and it is a minute old
    (left,) = [p for p in tmp_path.iterdir() if p != target]
    assert left.name.startswith(".big.txt.ccrobot-") and left.name.endswith(".tmp")
    assert stale_temporary_files(target) == []  # fresh: a writer might still be busy
    old = time.time() - 120
    os.utime(left, (old, old))
    assert stale_temporary_files(target) == [left]
    other = tmp_path / ".other.txt.ccrobot-x-1.abc.tmp"  # another target's: never touched
    other.write_text("x")
    write_text(target, "new\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "big.txt"]


def test_check_outputs(tmp_path):
    a = tmp_path / "a.csv"
    check_outputs([a])  # absent: fine
    a.write_text("x")
    with pytest.raises(OutputExistsError, match=r"a\.csv' exists: pass --force"):
        check_outputs([a])
    check_outputs([a], force=True)
    with pytest.raises(ValueError, match=r"a\.csv' is also an input"):
        check_outputs([a], force=True, inputs=[tmp_path / "." / "a.csv"])
    with pytest.raises(ValueError, match="named twice"):
        check_outputs([tmp_path / "b", tmp_path / "b"])
    with pytest.raises(WriteError, match="folder, not a file"):
        check_outputs([tmp_path])
    with pytest.raises(WriteError, match="a file, not a folder"):
        check_output_folder(a)


def test_check_regular_file(tmp_path):
    with pytest.raises(ValueError, match="not a regular file"):
        check_regular_file("/dev/zero", max_bytes=10)
    with pytest.raises(ValueError, match="is a folder"):
        check_regular_file(tmp_path, max_bytes=10)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_regular_file(tmp_path / "nope", max_bytes=10)
    big = tmp_path / "big"
    big.write_bytes(b"x" * 11)
    with pytest.raises(ValueError, match="is 11 bytes: must be at most 10"):
        check_regular_file(big, max_bytes=10)
    assert check_regular_file(big, max_bytes=11) == big


def test_a_live_writers_temporary_file_is_left_alone(tmp_path):
    target = tmp_path / "a.txt"
    mine = tmp_path / f".a.txt.ccrobot-{_host()}-{os.getppid()}.x.tmp"  # the parent: alive
    mine.write_text("x")
    os.utime(mine, (0, 0))
    assert stale_temporary_files(target) == []
    write_text(target, "new\n")
    assert mine.exists()


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_outputs_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        p = write_text(tmp_path / "a.txt", "x\n")
        with atomic_path(tmp_path / "b.h5") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "b.h5").stat().st_mode) == mode


def _special_targets(tmp_path):
    fifo = tmp_path / "fifo.png"
    os.mkfifo(fifo)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    link = tmp_path / "link.png"
    link.symlink_to(victim)
    dangling = tmp_path / "dangling.png"
    dangling.symlink_to(tmp_path / "nowhere")
    return victim, [(fifo, "a pipe"), (link, "a symbolic link"), (dangling, "a symbolic link")]


def test_force_never_replaces_a_pipe_or_a_symlink(tmp_path):
    victim, targets = _special_targets(tmp_path)
    for target, kind in targets:
        with pytest.raises(ValueError, match=f"is {kind}.*not a regular file.*even with --force"):
            check_outputs([target], force=True)
        with pytest.raises(ValueError, match=f"is {kind}"):
            write_text(target, "x")
        assert target.is_symlink() or stat.S_ISFIFO(target.lstat().st_mode)
    assert victim.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "dangling.png", "fifo.png", "link.png", "victim.txt"]  # fmt: skip


def test_cli_force_onto_a_pipe_or_symlink_is_a_bad_output(tmp_path, capsys):
    from ccrobot.cli import main

    victim, targets = _special_targets(tmp_path)
    for target, kind in targets:
        assert main(["solve", "--plot", str(target), "--force"]) == 2
        err = capsys.readouterr().err
        assert kind in err and err.count("\n") == 1
    assert victim.read_text() == "keep me\n"
