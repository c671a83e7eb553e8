"""Twin sessions that several processes of one test run need, built once and shared through a
file in pytest's cache folder (``.pytest_cache/d/twin-sessions``).

`make test` runs the suite in two xdist workers, then the timing tests alone in a third
process: without a shared file each of them simulates the same session again (the quick probe
session of seed 0: ~4 s of CPU, most of it the gauge calibration fit and the rod truth).

The file's name carries a key of everything the session is made from: the name of the session
(the caller's, naming the function and its arguments), SHA-256 over the path and bytes of every
file of the ``ccrobot`` package (its code and data: an edit, a mutant of ``tools/mutants.py``
or a checkout of another commit misses the cache), the versions of Python, numpy, scipy,
numba, llvmlite and h5py, and the CPU features numpy dispatches on. A file is written
atomically (``ccrobot.frames.write_recording``), replacing the files of the same session made
from earlier sources, and read through the guarded reader; one that cannot be read is rebuilt. Without pytest's cache (``-p no:cacheprovider``) every call builds.
"""

from __future__ import annotations

import hashlib
import platform
import re
import sys
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import numpy as np

FOLDER = "twin-sessions"


def _versions() -> str:
    import h5py
    import llvmlite
    import numba
    import scipy
    from numpy._core import _multiarray_umath

    found = sorted(k for k, v in getattr(_multiarray_umath, "__cpu_features__", {}).items() if v)
    return repr(
        (sys.version, platform.machine(), np.__version__, scipy.__version__,
         numba.__version__, llvmlite.__version__, h5py.__version__, found)
    )  # fmt: skip


def source_key(package: Path | None = None, versions: str | None = None) -> str:
    """First 16 hex digits of SHA-256 over every file of the package folder (relative path and
    bytes; ``__pycache__`` left out) and the library versions."""
    if package is None:
        import ccrobot

        package = Path(ccrobot.__file__).parent
    h = hashlib.sha256((_versions() if versions is None else versions).encode())
    for f in sorted(p for p in package.rglob("*") if p.is_file()):
        rel = f.relative_to(package)
        if "__pycache__" in rel.parts:
            continue
        h.update(rel.as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def _package_key() -> str:
    return source_key()


def shared_recording(config, name: str, build: Callable[[], object], key: str | None = None):
    """The recording ``build()`` returns, read from the shared file when one for ``name`` and
    this source (``key``, default :func:`source_key` of the installed package) exists, else
    built and written there for the other processes."""
    from ccrobot.frames import read_recording, write_recording

    cache = getattr(config, "cache", None)
    if cache is None:
        return build()
    path = Path(cache.mkdir(FOLDER)) / f"{name}-{key or _package_key()}.h5"
    if path.exists():
        try:
            return read_recording(path)
        except (OSError, ValueError):  # a broken file (a writer killed mid-way): rebuild
            pass
    rec = build()
    write_recording(rec, path)
    for old in path.parent.glob(f"{name}-*.h5"):  # the files of earlier sources
        if old != path and re.fullmatch(rf"{re.escape(name)}-[0-9a-f]{{16}}\.h5", old.name):
            old.unlink(missing_ok=True)
    return rec


def twin_session(config, protocol: str, *, progress=None, **kw):
    """The twin's session ``protocol`` (``"probe"``: ``ccrobot.twin.probe.run_probe``, else
    ``ccrobot.twin.protocols.run_protocol``) of the keyword arguments ``kw``, through
    :func:`shared_recording` under a name made of the protocol and ``kw`` (e.g.
    ``contact-quickTrue-seed5``): the same arguments give the same file in every process of a
    run, whichever test asks first. ``progress`` goes to the simulation when it runs."""
    from ccrobot.twin.probe import run_probe
    from ccrobot.twin.protocols import run_protocol

    name = "-".join([protocol, *(f"{k}{v}" for k, v in sorted(kw.items()))])
    if not re.fullmatch(r"[A-Za-z0-9_.]+(-[A-Za-z0-9_.]+)*", name):
        raise ValueError(f"twin_session: arguments {kw!r} do not make a file name")
    if protocol == "probe":
        return shared_recording(config, name, lambda: run_probe(progress=progress, **kw))
    return shared_recording(config, name, lambda: run_protocol(protocol, progress=progress, **kw))


def differences(a, b) -> list[str]:
    """What differs between two recordings, bit for bit (kind, meta, stream names, each
    stream's time and datasets with their dtypes); empty when they are the same."""
    out = []
    if a.kind != b.kind:
        out.append(f"kind {a.kind!r} != {b.kind!r}")
    if a.meta != b.meta:
        out.append("meta")
    if set(a.streams) != set(b.streams):
        return [*out, f"streams {sorted(a.streams)} != {sorted(b.streams)}"]
    for name, s in a.streams.items():
        t = b.streams[name]
        arrays = [("time", s.time, t.time)]
        if set(s.data) != set(t.data):
            out.append(f"{name}: datasets {sorted(s.data)} != {sorted(t.data)}")
            continue
        arrays += [(k, s.data[k], t.data[k]) for k in s.data]
        for key, x, y in arrays:
            x, y = np.asarray(x), np.asarray(y)
            same = x.dtype == y.dtype and x.shape == y.shape
            if same and x.dtype.kind == "f":
                same = np.array_equal(x.view(np.uint64 if x.itemsize == 8 else np.uint32),
                                      y.view(np.uint64 if y.itemsize == 8 else np.uint32))  # fmt: skip
            elif same:
                same = np.array_equal(x, y)
            if not same:
                out.append(f"{name}/{key}")
    return out
