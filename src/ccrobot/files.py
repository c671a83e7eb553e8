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
import stat
import tempfile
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
    "save_figure",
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
    if path.is_dir():
        raise WriteError(errno.EISDIR, "it is a folder, not a file", str(path))


@contextlib.contextmanager
def atomic_path(path: str | Path, *, mkdir: bool = True) -> Iterator[Path]:
    """A temporary path in ``path``'s folder, renamed to ``path`` when the block succeeds.

    For writers that need a file name (h5py). The temporary file is fsynced before the rename.
    Any OSError names ``path``; on any error the temporary file is removed and ``path`` is
    left as it was.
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
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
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
        raise ValueError(
            f"{what} {str(path)!r} is {st.st_size} bytes: must be at most {max_bytes}"
        )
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
