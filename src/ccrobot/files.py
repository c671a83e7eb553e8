"""Safe output files: every writer of ccrobot goes through :func:`atomic_write`.

A file is written to a temporary file in the target folder, flushed, fsynced and renamed over
the target (and the folder is fsynced), so an interrupted run leaves either the previous file
or the complete new one, never a truncated file under the target name. The temporary file is
removed on any error. Loaders additionally check each format's completion mark (see
docs/files-and-errors.md), so a file cut short by other means does not load either.

:func:`check_outputs` is the guard the command-line interface runs before any work: an
existing output is refused without ``force``, an output that is one of the inputs always.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with atomic_write(d / "a.txt") as f:
...     _ = f.write("hello\\n")
>>> (d / "a.txt").read_text()
'hello\\n'
>>> sorted(p.name for p in d.iterdir())  # no temporary file left behind
['a.txt']
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import socket
import stat
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

__all__ = [
    "OutputExistsError",
    "WriteError",
    "atomic_path",
    "atomic_write",
    "check_output_folder",
    "check_outputs",
    "check_regular_file",
    "remove_stale_temporary_files",
    "save_figure",
    "stale_temporary_files",
    "write_text",
]


class OutputExistsError(FileExistsError):
    """An output file exists and ``force`` was not given."""

    def __str__(self) -> str:
        return str(self.strerror)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class WriteError(OSError):
    """Writing an output failed (unwritable or missing folder, full disk, a file where a
    folder should be, ...): ``errno`` and ``strerror`` of the cause, ``filename`` the target."""

    def __str__(self) -> str:
        return f"cannot write {self.filename!r}: {self.strerror}"


def _io_error(exc: OSError, path: Path) -> WriteError:
    """A :class:`WriteError` naming the target ``path`` (not the temporary file)."""
    if isinstance(exc, WriteError):
        return exc
    return WriteError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path))


def _check_target(path: Path) -> None:
    """A folder is an I/O error; anything else that is not a regular file (a symlink, a
    pipe, a device, a socket) is refused as a bad output (it would be replaced by a file)."""
    try:
        st = os.lstat(path)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode):
        raise WriteError(errno.EISDIR, "it is a folder, not a file", str(path))
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(
            f"output {str(path)!r} is {_kind_of(st.st_mode)}, not a regular file: refusing "
            "to replace it (even with --force); name a regular file"
        )


def _kind_of(mode: int) -> str:
    for test, name in (
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a pipe (FIFO)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "a special file"  # pragma: no cover


def _umask() -> int:
    """The process's umask (read without changing it where /proc allows)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # pragma: no cover - platforms without /proc
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


#: Temporary files are named ``.<name>.ccrobot-<host>-<pid>.<random>.tmp``: a user can tell
#: them, and the next write of the same target removes those a dead process left.
_TMP_TAG = ".ccrobot-"
_STALE_AGE_S = 60.0


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname())[:32] or "host"


def _tmp_prefix(path: Path) -> str:
    return f".{path.name}{_TMP_TAG}{_host()}-{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # alive but not ours (EPERM)
        return True
    return True


def stale_temporary_files(path: str | Path) -> list[Path]:
    """Temporary files of ``path`` that a killed writer on this host left behind: named by
    :func:`atomic_path`, their process gone, untouched for a minute."""
    path = Path(path)
    pattern = re.compile(re.escape(f".{path.name}{_TMP_TAG}{_host()}-") + r"(\d+)\.[^/]*\.tmp$")
    out = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return out
    now = time.time()
    for e in entries:
        m = pattern.match(e.name)
        if m is None or int(m.group(1)) == os.getpid() or _pid_alive(int(m.group(1))):
            continue
        try:
            st = os.lstat(e.path)
        except OSError:
            continue
        if stat.S_ISREG(st.st_mode) and now - st.st_mtime > _STALE_AGE_S:
            out.append(Path(e.path))
    return sorted(out)


def remove_stale_temporary_files(path: str | Path) -> list[Path]:
    """Remove :func:`stale_temporary_files` of ``path``; returns those removed."""
    removed = []
    for p in stale_temporary_files(path):
        try:
            p.unlink()
            removed.append(p)
        except OSError:
            pass
    return removed


@contextlib.contextmanager
def atomic_path(
    path: str | Path, *, mkdir: bool = True, clean_stale: bool = True
) -> Iterator[Path]:
    """A temporary path in ``path``'s folder, renamed to ``path`` when the block succeeds.

    For writers that need a file name (h5py). The temporary file is fsynced before the rename.
    Any OSError names ``path``; on any error the temporary file is removed and ``path`` is
    left as it was. The file gets mode ``0o666 & ~umask`` (what ``open`` would give). The
    temporary file is named ``.<name>.ccrobot-<host>-<pid>.<random>.tmp``; with
    ``clean_stale`` the ones of ``path`` that a killed process left (:func:`stale_temporary_files`)
    are removed first. An existing ``path`` that is not a regular file (a symlink, a pipe, a
    device) is refused with a ``ValueError``; a folder with a :class:`WriteError`.
    """
    path = Path(path)
    _check_target(path)
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise WriteError(
                    errno.ENOTDIR, f"{str(parent)!r} is a file, not a folder", str(path)
                )
            break
    try:
        if mkdir:
            path.parent.mkdir(parents=True, exist_ok=True)
        if clean_stale:
            remove_stale_temporary_files(path)
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=".tmp", dir=path.parent)
        try:
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600: honour the umask
        finally:
            os.close(fd)
    except OSError as exc:
        raise _io_error(exc, path) from None
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        fd = os.open(tmp_path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        _check_target(path)  # not turned into a special file since the check
        os.replace(tmp_path, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        tmp_path.unlink(missing_ok=True)
        raise _io_error(exc, path) from None
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_write(
    path: str | Path, mode: str = "w", *, newline: str | None = None, mkdir: bool = True
) -> Iterator[IO]:
    """An open file (``mode`` "w" text or "wb" binary) that becomes ``path`` when the block
    succeeds: temporary file in the same folder, flush, fsync, rename, fsync of the folder.

    Raises
    ------
    WriteError
        An OSError with the cause's errno and reason and ``filename`` = ``path`` (never the
        temporary name). ``path`` is unchanged and no temporary file is left.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode = {mode!r}: must be 'w' or 'wb'")
    with atomic_path(path, mkdir=mkdir) as tmp:
        kw = {} if mode == "wb" else {"encoding": "utf-8", "newline": newline}
        with open(tmp, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    path = Path(path)
    with atomic_write(path) as f:
        f.write(text)
    return path


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def check_outputs(
    outputs: Iterable[str | Path], *, force: bool = False, inputs: Iterable[str | Path] = ()
) -> None:
    """Refuse outputs before any work is done.

    Raises
    ------
    ValueError
        An output is one of the ``inputs`` (never overwritten, even with ``force``), or two
        outputs are the same file.
    WriteError
        An output is an existing folder.
    OutputExistsError
        An output exists and ``force`` is False; the message names it and suggests --force.
    """
    outs = [Path(p) for p in outputs]
    ins = [Path(p) for p in inputs]
    for i, out in enumerate(outs):
        for inp in ins:
            if _same_file(out, inp):
                raise ValueError(
                    f"output {str(out)!r} is also an input: refusing to overwrite it "
                    "(choose another output name)"
                )
        for other in outs[:i]:
            if _same_file(out, other):
                raise ValueError(f"output {str(out)!r} is named twice")
        _check_target(out)
        if out.exists() and not force:
            raise OutputExistsError(
                errno.EEXIST, f"output {str(out)!r} exists: pass --force to replace it"
            )


def check_regular_file(path: str | Path, *, max_bytes: int, what: str = "file") -> Path:
    """``path`` as a Path if it is an existing regular file of at most ``max_bytes``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        A folder, a device, a pipe or other non-regular file, or larger than ``max_bytes``.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(errno.ENOENT, f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ValueError(f"{what} {str(path)!r}: cannot read it ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {str(path)!r} is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {str(path)!r} is not a regular file (a device or a pipe?)")
    if st.st_size > max_bytes:
        raise ValueError(f"{what} {str(path)!r} is {st.st_size} bytes: must be at most {max_bytes}")
    return path


def save_figure(fig, path: str | Path, **savefig_kwargs) -> Path:
    """``fig.savefig`` through :func:`atomic_write` (format from the suffix of ``path``).

    A full disk or an unwritable folder raises an OSError naming ``path`` and leaves no file.
    """
    path = Path(path)
    fmt = savefig_kwargs.pop("format", None) or path.suffix.lstrip(".").lower() or "png"
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=fmt, **savefig_kwargs)
    return path


def check_output_folder(path: str | Path) -> Path:
    """``path`` as a Path unless it exists and is not a folder (:class:`WriteError`)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise WriteError(errno.ENOTDIR, "it is a file, not a folder", str(path))
    return path
