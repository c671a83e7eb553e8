"""Run a snippet in a fresh Python process with an empty numba cache and read back which of
the package's compiled functions it compiled, with their signatures (a warm cache loads only
the entry points, so their callees would show no signatures at all).

What the fresh process compiled is then shared with this test run (:func:`share_compiled`):
the rod and the statics solve path, ~55 s and ~37 s CPU, are compiled once per `make test`
instead of once in the fresh process and again in a worker."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

from ccrobot import _numba_cache

_REPORT = """
import json, sys
from numba.core.registry import CPUDispatcher
sigs = {}
for name, mod in list(sys.modules.items()):
    if name.startswith("ccrobot"):
        for key, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                sigs[f"{name}.{key}"] = [str(s) for s in obj.signatures]
print(json.dumps(sigs))
"""


def compiled_signatures(
    snippet: str, cache_dir: Path, timeout_s: float, *, share: bool = True
) -> dict[str, list[str]]:
    """{module.function: [signature, ...]} of every ``ccrobot`` dispatcher after ``snippet``
    ran in a fresh process whose ``NUMBA_CACHE_DIR`` is ``cache_dir`` (empty: cold).

    ``share``: copy what it compiled into this run's cache (:func:`share_compiled`); pass
    False for a snippet that changes how numba compiles (its config, flags or the package's
    source), whose code must not stand in for the package's own."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run(
        [sys.executable, "-c", snippet + _REPORT],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=timeout_s,
    ).stdout
    if share:
        share_compiled(cache_dir)
    return json.loads(out.splitlines()[-1])


def share_compiled(cache_dir: Path, base: Path | None = None) -> int:
    """Copy each compiled function of the numba cache ``cache_dir`` that the cache ``base``
    (default: this process's, ``ccrobot._numba_cache.configured``) lacks altogether; returns how
    many. Both are keyed by the same source (``<base>/<key>/...``, the same relative paths).

    A function whose index already exists in ``base`` is left alone (its overloads there may
    differ); otherwise its data files are copied before its index, each under a temporary name
    and renamed, as numba writes them, so that a reader never sees a partial file, and a
    reader that finds no index compiles as before."""
    base = _numba_cache.configured if base is None else base
    if base is None or Path(base).resolve() == Path(cache_dir).resolve():
        return 0
    shared = 0
    for index in sorted(Path(cache_dir).rglob("*.nbi")):
        rel = index.relative_to(cache_dir)
        dest = Path(base) / rel
        stem = index.name[: -len(".nbi")]
        if dest.parent.is_dir() and any(dest.parent.glob(f"{stem}.*")):
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        for f in [*sorted(index.parent.glob(f"{stem}.*.nbc")), index]:
            tmp = dest.parent / f".{f.name}.{uuid.uuid4().hex}.tmp"
            shutil.copyfile(f, tmp)
            os.replace(tmp, dest.parent / f.name)
        shared += 1
    return shared
