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
import tempfile
import threading
import uuid
from pathlib import Path

from ccrobot import _numba_cache
from ccrobot._numba_cache_lock import _flock

_MARK = "ccrobot-compiled-signatures: "
_REPORT = f"""
import json, sys
from numba.core.registry import CPUDispatcher
sigs = {{}}
for name, mod in list(sys.modules.items()):
    if name.startswith("ccrobot"):
        for key, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                sigs[f"{{name}}.{{key}}"] = [str(s) for s in obj.signatures]
print({_MARK!r} + json.dumps(sigs), flush=True)
"""


def compiled_signatures(
    snippet: str,
    cache_dir: Path,
    timeout_s: float,
    *,
    share: bool = True,
    after: str = "",
    args: tuple[str, ...] = (),
    env: dict[str, str] | None = None,
) -> dict[str, list[str]]:
    """{module.function: [signature, ...]} of every ``ccrobot`` dispatcher after ``snippet``
    ran in a fresh process whose ``NUMBA_CACHE_DIR`` is ``cache_dir`` (empty: cold).

    ``after``: more code that the same process runs once the signatures are read (what it
    compiles is not in the answer); ``args``: the process's ``sys.argv[1:]``; ``env``: more
    environment variables. ``share``: copy what it compiled into this run's cache
    (:func:`share_compiled`), as soon as the signatures are read (while ``after`` runs) and
    again at the end; pass False for a snippet that changes how numba compiles (its config,
    flags or the package's source), whose code must not stand in for the package's own."""
    cmd = [sys.executable, "-c", snippet + _REPORT + after, *args]
    full_env = dict(os.environ, **(env or {}), NUMBA_CACHE_DIR=str(cache_dir))
    sigs = None
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, env=full_env, stdout=subprocess.PIPE, stderr=err, text=True)
        killed = threading.Event()

        def kill():
            killed.set()
            proc.kill()

        timer = threading.Timer(timeout_s, kill)
        timer.start()
        try:
            for line in proc.stdout:
                if line.startswith(_MARK):
                    sigs = json.loads(line[len(_MARK) :])
                    if share:
                        share_compiled(cache_dir)
            rc = proc.wait()
        finally:
            timer.cancel()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stdout.close()
        err.seek(0)
        if killed.is_set():
            raise subprocess.TimeoutExpired(cmd, timeout_s, stderr=err.read())
        if rc != 0:
            raise subprocess.CalledProcessError(rc, cmd, stderr=err.read())
    if sigs is None:
        raise RuntimeError("the fresh process printed no signatures")
    if share and after:
        share_compiled(cache_dir)  # what ``after`` compiled
    return sigs


def share_compiled(cache_dir: Path, base: Path | None = None) -> int:
    """Copy each compiled function of the numba cache ``cache_dir`` that the cache ``base``
    (default: this process's, ``ccrobot._numba_cache.configured``) lacks altogether; returns how
    many. Both are keyed by the same source (``<base>/<key>/...``, the same relative paths).

    A function whose index already exists in ``base`` is left alone (its overloads there may
    differ); otherwise its data files are copied before its index, each under a temporary name
    and renamed, as numba writes them, so that a reader never sees a partial file, and a
    reader that finds no index compiles as before. Safe while a process still compiles into
    ``cache_dir``: ccrobot's saves write a function's data before its index, and the copy
    holds the lock those saves take on the destination's index."""
    base = _numba_cache.configured if base is None else base
    if base is None or Path(base).resolve() == Path(cache_dir).resolve():
        return 0
    shared = 0
    for index in sorted(Path(cache_dir).rglob("*.nbi")):
        rel = index.relative_to(cache_dir)
        dest = Path(base) / rel
        stem = index.name[: -len(".nbi")]
        dest.parent.mkdir(parents=True, exist_ok=True)
        # under the lock that ccrobot's saves hold (ccrobot/_numba_cache_lock.py): a worker
        # that saves this function now cannot pair its index with these data files
        with _flock(str(dest) + ".lock"):
            if dest.exists() or any(dest.parent.glob(f"{stem}.*.nbc")):
                continue
            for f in [*sorted(index.parent.glob(f"{stem}.*.nbc")), index]:
                tmp = dest.parent / f".{f.name}.{uuid.uuid4().hex}.tmp"
                shutil.copyfile(f, tmp)
                os.replace(tmp, dest.parent / f.name)
        shared += 1
    return shared
