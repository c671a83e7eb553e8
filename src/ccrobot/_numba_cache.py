"""Key numba's on-disk cache to the package source, so that no process runs stale kernels.

numba's cache checks only the source file of the function it compiled (its mtime and size):
after an edit to a callee in another file, a caller's cached machine code keeps the old callee
inlined (measured on the capstan kernel and its callers). So the cache folder is keyed by the
content of every ``*.py`` file of the package: ``<base>/<hash>``, where ``<base>`` is
``NUMBA_CACHE_DIR`` when set (the Makefile sets ``.numba_cache``), else
``$XDG_CACHE_HOME/ccrobot/numba`` (``~/.cache/ccrobot/numba``). Any edit anywhere in the
package gives a new, empty folder and a full recompile; an unchanged tree reuses its folder.

:func:`configure` runs first thing in ``ccrobot/__init__.py``, before any kernel module is
imported (numba binds a function's cache folder when the function is decorated), so it covers
every entry point: the CLI, the tests, ``make``, user scripts. It sets ``NUMBA_CACHE_DIR`` (so
child processes agree; a value that already ends in the current hash is kept as is) and, if
numba is already imported, ``numba.config.CACHE_DIR``. This module imports only the standard
library (it runs before numpy and numba are imported). ``CCROBOT_NUMBA_CACHE_KEYED=0`` turns
the keying off (numba's own behaviour; not recommended).

Old folders are pruned (:func:`prune`): every edit leaves a folder of up to ~30 MB behind, so
:func:`configure` stamps its folder as used (``.last-used``) and removes sibling hash folders
(16 hex digits, nothing else) not used for ``MAX_AGE_S`` (7 days), or, beyond the ``KEEP``
(8) most recently used, not used for ``GRACE_S`` (1 day): a folder used today, possibly by
another checkout that shares the base folder, is never removed. ``CCROBOT_NUMBA_CACHE_PRUNE=0``
turns pruning off.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time
from pathlib import Path

__all__ = ["configure", "is_cold", "keyed_cache_dir", "prune", "source_hash"]

ENV = "NUMBA_CACHE_DIR"
#: A sibling hash folder unused for this long is removed [s] (7 days).
MAX_AGE_S = 7 * 86400.0
#: How many recently used hash folders are kept however many there are.
KEEP = 8
#: Beyond ``KEEP``, a folder unused for this long is removed [s] (1 day).
GRACE_S = 86400.0
STAMP = ".last-used"
_HASH_NAME = re.compile(r"[0-9a-f]{16}")
#: The folder the last :func:`configure` chose (None before, or when keying is off).
configured: Path | None = None


def source_hash(root: str | Path) -> str:
    """First 16 hex digits of SHA-256 over the relative path and content of every ``*.py``
    file under ``root`` (sorted), so any edit, new file, removal or rename changes it."""
    root = Path(root)
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        if "__pycache__" in p.parts:
            continue
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _default_base() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "ccrobot" / "numba"


def keyed_cache_dir(root: str | Path, base: str | Path | None = None) -> Path:
    """``<base>/<source_hash(root)>``; ``base`` defaults to ``NUMBA_CACHE_DIR`` or the user
    cache. A ``base`` whose last component already is the hash is returned unchanged."""
    key = source_hash(root)
    if base is None:
        base = os.environ.get(ENV) or _default_base()
    base = Path(base)
    return base if base.name == key else base / key


def _last_used(folder: Path) -> float:
    try:
        return (folder / STAMP).stat().st_mtime
    except OSError:
        return folder.stat().st_mtime


def prune(base: str | Path, current: str | Path, now: float | None = None) -> list[Path]:
    """Remove the stale sibling hash folders of ``current`` under ``base`` (see the module
    docstring); returns the folders removed. Only real folders whose name is 16 hex digits
    are considered (no symlinks, files or other names); ``current`` is never removed; errors
    are ignored (pruning is best effort and never stops an import)."""
    base, current = Path(base), Path(current)
    now = time.time() if now is None else now
    try:
        entries = [d for d in base.iterdir() if _HASH_NAME.fullmatch(d.name)
                   and d.name != current.name and d.is_dir() and not d.is_symlink()]
        aged = sorted(((now - _last_used(d), d) for d in entries), key=lambda t: t[0])
    except OSError:
        return []
    removed = []
    for rank, (age, d) in enumerate(aged, start=1):  # rank 1: the most recent sibling
        # the current folder counts as one of the KEEP most recent
        if age > MAX_AGE_S or (rank >= KEEP and age > GRACE_S):
            shutil.rmtree(d, ignore_errors=True)
            if not d.exists():
                removed.append(d)
    return removed


def _mark_used(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / STAMP).touch()
    except OSError:
        pass


def is_cold(folder: str | Path | None = None) -> bool:
    """True when ``folder`` (default: the one :func:`configure` chose) holds no compiled
    kernel yet (no numba index file ``*.nbi`` anywhere below it): the next kernel call
    compiles. Cheap: it stops at the first index file. False when keying is off and no folder
    is given (the cache is then numba's own business)."""
    folder = configured if folder is None else Path(folder)
    if folder is None:
        return False
    stack = [str(folder)]
    while stack:
        try:
            with os.scandir(stack.pop()) as it:
                for entry in it:
                    if entry.name.endswith(".nbi"):
                        return False
                    if entry.is_dir(follow_symlinks=False):
                        stack.append(entry.path)
        except OSError:
            continue
    return True


def configure(root: str | Path | None = None) -> Path | None:
    """Point numba's cache at :func:`keyed_cache_dir` for the package at ``root`` (default:
    this package); returns the folder (None when turned off by CCROBOT_NUMBA_CACHE_KEYED=0)."""
    if os.environ.get("CCROBOT_NUMBA_CACHE_KEYED", "1") == "0":
        return None
    global configured
    root = Path(__file__).parent if root is None else Path(root)
    folder = keyed_cache_dir(root)
    configured = folder
    os.environ[ENV] = str(folder)
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: numba read the variable already
        numba.config.CACHE_DIR = str(folder)
    if os.environ.get("CCROBOT_NUMBA_CACHE_PRUNE", "1") != "0":
        _mark_used(folder)
        prune(folder.parent, folder)
    return folder
