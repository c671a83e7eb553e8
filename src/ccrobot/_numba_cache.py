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
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["configure", "keyed_cache_dir", "source_hash"]

ENV = "NUMBA_CACHE_DIR"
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
    return folder
