"""One writer at a time per numba cache index, for ccrobot's cache folders.

numba's ``IndexDataCacheFile.save`` reads a function's index, picks a data file name
(``<name>.<n>.nbc``, the first number the index does not use), writes the index and then the
data. Two processes that save different signatures of one function at the same moment (two
test workers, two Dask workers, a user's two scripts) both pick ``.1.nbc``: the index of one
and the data of the other can win, and a later process loads machine code compiled for
another signature under this one's key (measured: a cached statics entry point that ignored
the start an identification asked for; fresh-cache runs were right).

:func:`install` replaces ``save`` for caches under the given base folders with one that holds
an exclusive ``flock`` on ``<index>.lock`` while it reads the index, writes the data, then
writes the index (data first: a reader that sees the new entry finds its data). numba's
readers take no lock; both files are replaced atomically (numba writes a temporary file and
renames it), so a reader sees the old index or the new one, each with its data. Where
``fcntl`` is missing (Windows) numba's own ``save`` is kept.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["install", "locked_save"]

_bases: set[Path] = set()
_original = None


@contextlib.contextmanager
def _flock(path: str):
    import fcntl

    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def locked_save(self, key, data) -> None:
    """numba's ``IndexDataCacheFile.save`` with one writer at a time (see the module notes)."""
    with _flock(self._index_path + ".lock"):
        overloads = self._load_index()
        name = overloads.get(key)
        if name is None:
            used = set(overloads.values())
            n = 1
            while self._data_name(n) in used:
                n += 1
            name = self._data_name(n)
        self._save_data(name, data)
        overloads[key] = name
        self._save_index(overloads)


def _save(self, key, data) -> None:
    path = Path(self._cache_path).resolve()
    if any(path == b or b in path.parents for b in _bases):
        return locked_save(self, key, data)
    return _original(self, key, data)


def install(base: str | Path) -> bool:
    """Lock the saves of numba caches under ``base`` (once per process; more bases may be
    added). Returns False where ``fcntl`` is missing."""
    global _original
    try:
        import fcntl  # noqa: F401
    except ImportError:
        return False
    from numba.core.caching import IndexDataCacheFile

    _bases.add(Path(base).resolve())
    if _original is None:
        _original = IndexDataCacheFile.save
        IndexDataCacheFile.save = _save
    return True
