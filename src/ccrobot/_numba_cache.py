"""Key numba's on-disk cache per kernel module on the source it depends on.

numba's cache checks only the source file of the function it compiled (its mtime and size):
after an edit to a callee in another file, a caller's cached machine code keeps the old callee
inlined (measured on the capstan kernel and its callers). So every compiled function of the
package is cached under a key of its module: the first 16 hex digits of SHA-256 over the
relative path and content of that module and of every package module it imports, directly or
through others (:func:`dependencies` reads the import statements, wherever they stand, with
``from pkg import sub`` resolved to the submodule). An edit to a module recompiles the
kernels of the modules that depend on it, and nothing else: an edit to a CLI docstring
recompiles no kernel; an unchanged tree reuses every kernel.

The kernels of a module are cached in ``<base>/<key>`` (numba's own index there also records
the key as its source stamp), where ``<base>`` is ``NUMBA_CACHE_DIR`` when set (the Makefile
sets ``.numba_cache``), else ``$XDG_CACHE_HOME/ccrobot/numba`` (``~/.cache/ccrobot/numba``).
Two checkouts that share a base folder share every kernel whose dependencies agree.

:func:`configure` runs first thing in ``ccrobot/__init__.py``, before any kernel module is
imported (numba picks a function's cache locator when the function is decorated): it puts a
cache locator (:class:`KeyedLocator`) ahead of numba's own for every file under the package
folder, so it covers every entry point: the CLI, the tests, ``make``, user scripts. Other
code's numba functions keep numba's own behaviour. ``CCROBOT_NUMBA_CACHE_KEYED=0`` turns the
keying off (numba's own behaviour; not recommended).

Old folders are pruned (:func:`prune`, at the end of the process, when every folder in use
has been stamped): each module edit leaves a folder of its kernels behind, so a folder is
stamped as used (``.last-used``) whenever a kernel of it is decorated, and hash folders (16 hex
digits, nothing else) not used for ``MAX_AGE_S`` (7 days), or, beyond the ``KEEP`` (256) most
recently used, not used for ``GRACE_S`` (1 day), are removed: a folder used today, possibly by
another checkout that shares the base folder, is never removed. ``CCROBOT_NUMBA_CACHE_PRUNE=0``
turns pruning off.
"""

from __future__ import annotations

import ast
import atexit
import hashlib
import os
import re
import shutil
import time
from functools import lru_cache
from pathlib import Path

__all__ = [
    "KeyedLocator",
    "configure",
    "dependencies",
    "is_cold",
    "kernel_folder",
    "module_key",
    "prune",
]

ENV = "NUMBA_CACHE_DIR"
#: A hash folder unused for this long is removed [s] (7 days).
MAX_AGE_S = 7 * 86400.0
#: How many recently used hash folders are kept however many there are.
KEEP = 256
#: Beyond ``KEEP``, a folder unused for this long is removed [s] (1 day).
GRACE_S = 86400.0
STAMP = ".last-used"
_HASH_NAME = re.compile(r"[0-9a-f]{16}")
#: The base folder the last :func:`configure` chose (None before, or when keying is off).
configured: Path | None = None
#: Package folders whose kernels are keyed, and the base folder of each.
_roots: dict[Path, Path] = {}
_stamped: set[Path] = set()


def _module_file(root: Path, parts: tuple[str, ...]) -> Path | None:
    """The file of module ``root.name.<parts>`` (a module or a package's __init__)."""
    p = root.joinpath(*parts)
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return None


def _statements(body):
    """Every statement of a body, nested bodies (functions, classes, branches, loops, with,
    try) included: where an import statement can stand; expressions are not visited."""
    for node in body:
        yield node
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            inner = getattr(node, field, None)
            if inner:
                yield from _statements(inner)


@lru_cache(maxsize=4096)
def _direct_dependencies(root: Path, path: Path, mtime_ns: int) -> frozenset[Path]:
    """Package modules that ``path`` imports directly (any import statement in the file)."""
    package = root.name
    here = path.relative_to(root).parts[:-1]  # the package the file belongs to
    found: set[Path] = set()
    tree = ast.parse(path.read_bytes(), filename=str(path))
    for node in _statements(tree.body):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = tuple(alias.name.split("."))
                if parts[0] == package:
                    f = _module_file(root, parts[1:])
                    if f is not None:
                        found.add(f)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                parts = base + tuple(node.module.split(".") if node.module else ())
            elif node.module and node.module.split(".")[0] == package:
                parts = tuple(node.module.split(".")[1:])
            else:
                continue
            module = _module_file(root, parts)
            for alias in node.names:
                sub = _module_file(root, (*parts, alias.name))
                if sub is not None:  # ``from pkg import submodule``
                    found.add(sub)
                elif module is not None:
                    found.add(module)
    found.discard(path)
    return frozenset(found)


def dependencies(root: str | Path, path: str | Path) -> list[Path]:
    """``path`` and every module of the package at ``root`` it imports, directly or through
    other package modules, sorted."""
    root, path = Path(root).resolve(), Path(path).resolve()
    seen = {path}
    todo = [path]
    while todo:
        p = todo.pop()
        for d in _direct_dependencies(root, p, p.stat().st_mtime_ns):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return sorted(seen)


def module_key(root: str | Path, path: str | Path) -> str:
    """First 16 hex digits of SHA-256 over the relative path and content of ``path`` and of
    its :func:`dependencies`: the cache key of the kernels defined in ``path``."""
    root = Path(root).resolve()
    h = hashlib.sha256()
    for p in dependencies(root, path):
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1024)
def _process_key(root: Path, path: Path) -> str:
    """:func:`module_key`, once per module and process (for the module's every kernel)."""
    return module_key(root, path)


def _default_base() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "ccrobot" / "numba"


def _last_used(folder: Path) -> float:
    try:
        return (folder / STAMP).stat().st_mtime
    except OSError:
        return folder.stat().st_mtime


def prune(base: str | Path, now: float | None = None) -> list[Path]:
    """Remove the stale hash folders under ``base`` (see the module docstring); returns the
    folders removed. Only real folders whose name is 16 hex digits are considered (no
    symlinks, files or other names); errors are ignored (pruning is best effort)."""
    base = Path(base)
    now = time.time() if now is None else now
    try:
        entries = [
            d
            for d in base.iterdir()
            if _HASH_NAME.fullmatch(d.name) and d.is_dir() and not d.is_symlink()
        ]
        aged = sorted(((now - _last_used(d), d) for d in entries), key=lambda t: t[0])
    except OSError:
        return []
    removed = []
    for rank, (age, d) in enumerate(aged, start=1):  # rank 1: the most recently used
        if age > MAX_AGE_S or (rank > KEEP and age > GRACE_S):
            shutil.rmtree(d, ignore_errors=True)
            if not d.exists():
                removed.append(d)
    return removed


def _mark_used(folder: Path) -> None:
    if folder in _stamped:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / STAMP).touch()
        _stamped.add(folder)
    except OSError:
        pass


#: The module whose kernels every command compiles first (the statics solver's entry points).
FIRST_KERNELS = "statics/_entry.py"


def kernel_folder(base: str | Path, root: str | Path | None = None) -> Path:
    """The folder under ``base`` that holds the compiled kernels of :data:`FIRST_KERNELS` for
    the source at ``root`` (default: this package)."""
    root = (Path(__file__).parent if root is None else Path(root)).resolve()
    return Path(base) / module_key(root, root / FIRST_KERNELS)


def is_cold(folder: str | Path | None = None) -> bool:
    """True when ``folder`` holds no compiled kernel yet (no numba index file ``*.nbi``
    anywhere below it): the next kernel call compiles. ``folder`` defaults to
    :func:`kernel_folder` of the base folder :func:`configure` chose, so an edit to the
    solver's source makes the cache cold again. Cheap: it stops at the first index file.
    False when keying is off and no folder is given (the cache is then numba's own business)."""
    if folder is None:
        if configured is None:
            return False
        folder = kernel_folder(configured)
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


def _locator_class():
    from numba.core.caching import _CacheLocator

    class _Keyed(_CacheLocator):
        """numba cache locator of a package function: folder and source stamp from
        :func:`module_key` of its module."""

        def __init__(self, py_func, py_file: str, folder: Path, key: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._folder = folder
            self._key = key

        def get_cache_path(self) -> str:
            return str(self._folder)

        def get_source_stamp(self) -> str:
            return self._key

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                path = Path(py_file).resolve()
            except (OSError, TypeError):
                return None
            for root, base in _roots.items():
                if root in path.parents and path.suffix == ".py" and path.is_file():
                    key = _process_key(root, path)
                    self = cls(py_func, py_file, base / key, key)
                    try:
                        self.ensure_cache_path()
                    except OSError:
                        return None  # no writable folder: numba's own locators decide
                    _mark_used(self._folder)
                    return self
            return None

    return _Keyed


KeyedLocator = None  # the numba locator class, made by the first configure()


def _prune_at_exit() -> None:
    if os.environ.get("CCROBOT_NUMBA_CACHE_PRUNE", "1") != "0":
        for base in set(_roots.values()):
            prune(base)


def configure(root: str | Path | None = None) -> Path | None:
    """Key the numba cache of every kernel under the package at ``root`` (default: this
    package) per module (:func:`module_key`), in the base folder (``NUMBA_CACHE_DIR`` or the
    user cache); returns the base folder (None when turned off by
    CCROBOT_NUMBA_CACHE_KEYED=0)."""
    if os.environ.get("CCROBOT_NUMBA_CACHE_KEYED", "1") == "0":
        return None
    global configured, KeyedLocator
    root = (Path(__file__).parent if root is None else Path(root)).resolve()
    base = Path(os.environ.get(ENV) or _default_base())
    from numba.core.caching import CacheImpl

    if KeyedLocator is None:
        KeyedLocator = _locator_class()
        atexit.register(_prune_at_exit)
    if KeyedLocator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, KeyedLocator)
    _roots[root] = base
    configured = base
    from ccrobot._numba_cache_lock import install

    install(base)  # one writer at a time per function's index (ccrobot/_numba_cache_lock.py)
    return base
