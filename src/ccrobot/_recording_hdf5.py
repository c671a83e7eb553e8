"""HDF5 reading and writing of the session format of :mod:`ccrobot.frames` (private).

Use :func:`ccrobot.frames.read_recording` and :func:`ccrobot.frames.write_recording`; the
format, the schema and the limits (``MAX_DATASET_BYTES``, ...) are defined in
:mod:`ccrobot.frames` and looked up there at call time (``frames`` imports this module, so it
is not imported here at import time).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ccrobot.files import atomic_path

if TYPE_CHECKING:
    from ccrobot.frames import Recording

__all__ = ["read_recording", "write_recording"]


def write_recording(recording: Recording, path: str | Path) -> Path:
    """Write ``recording`` to an HDF5 file in the session format; returns the path.

    Written through :func:`ccrobot.files.atomic_path` (temporary file in the target folder,
    fsync, rename): never a half-written file under ``path``. The root attributes
    ``complete`` (True) and ``n_samples`` (JSON: stream -> sample count) are written last;
    :func:`read_recording` refuses a file without them.
    """
    import h5py

    from ccrobot import frames

    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = frames.FORMAT
            f.attrs["format_version"] = frames.FORMAT_VERSION
            f.attrs["kind"] = recording.kind
            f.attrs["meta"] = json.dumps(recording.meta)
            for name, s in recording.streams.items():
                g = f.create_group(name)
                d = g.create_dataset("time", data=s.time, compression="gzip")
                d.attrs["unit"] = "s"
                for key, a in s.data.items():
                    d = g.create_dataset(key, data=a, compression="gzip")
                    d.attrs["unit"] = frames.SCHEMA[name][key].unit
            f.flush()
            # the completion mark, last
            counts = {name: int(s.time.size) for name, s in recording.streams.items()}
            f.attrs["n_samples"] = json.dumps(counts)
            f.attrs["complete"] = True
    return path


def _attr(f: Any, key: str) -> Any:
    v = f.attrs.get(key)
    if isinstance(v, bytes):
        v = v.decode()
    return v.item() if isinstance(v, np.generic) else v


def read_recording(path: str | Path, *, kind: str | None = None) -> Recording:
    """Read and validate a session file; nothing is read before its declared shape passed.

    Parameters
    ----------
    path : str or Path
    kind : str, optional
        Demand this ``kind`` attribute.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not HDF5, wrong or missing ``format``/``format_version``/``kind``, a link or external
        storage, an unknown stream or dataset, a shape, dtype or sample count outside the
        schema; the message names the file, the group, the dataset, the value and the range.
    """
    import h5py

    from ccrobot import frames

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"session file {str(path)!r} does not exist")
    where = f"session file {str(path)!r}"
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ValueError(f"{where}: not an HDF5 file ({e})") from None
    with f:
        fmt = _attr(f, "format")
        if fmt != frames.FORMAT:
            got = "no 'format' attribute" if fmt is None else f"format = {fmt!r}"
            raise ValueError(f"{where}: {got}: must be {frames.FORMAT!r}")
        ver = _attr(f, "format_version")
        if ver != frames.FORMAT_VERSION:
            raise ValueError(
                f"{where}: format_version {ver!r} is not supported (this ccrobot reads "
                f"{frames.FORMAT_VERSION})"
            )
        got_kind = _attr(f, "kind")
        if not isinstance(got_kind, str) or (kind is not None and got_kind != kind):
            raise ValueError(f"{where}: kind = {got_kind!r}: must be {kind or 'a string'!r}")
        try:
            meta = json.loads(_attr(f, "meta") or "{}")
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: attribute meta is not JSON ({e})") from None
        complete = _attr(f, "complete")
        if complete is not True:
            raise ValueError(
                f"{where}: no completion mark (root attribute complete = True is "
                f"{'missing' if complete is None else repr(complete)}): the file was not "
                "written to the end (interrupted?) and is refused"
            )
        try:
            declared = json.loads(_attr(f, "n_samples") or "")
            if not isinstance(declared, dict):
                raise ValueError("not an object")
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"{where}: root attribute n_samples is not a JSON object ({e})"
            ) from None
        plan: dict[str, list[str]] = {}
        for gname in f:
            link = f.get(gname, getlink=True)
            if not isinstance(link, h5py.HardLink):
                raise ValueError(f"{where}: /{gname} is a {type(link).__name__}: links refused")
            if gname not in frames.SCHEMA:
                raise ValueError(
                    f"{where}: /{gname}: unknown stream; allowed: {', '.join(frames.SCHEMA)}"
                )
            g = f[gname]
            if not isinstance(g, h5py.Group):
                raise ValueError(f"{where}: /{gname} must be a group (a stream)")
            if "time" not in g:
                raise ValueError(f"{where}: /{gname}/time: missing")
            n = None
            for dname in g:
                dlink = g.get(dname, getlink=True)
                if not isinstance(dlink, h5py.HardLink):
                    kind_ = type(dlink).__name__
                    raise ValueError(f"{where}: /{gname}/{dname} is a {kind_}: links refused")
                d = g[dname]
                if not isinstance(d, h5py.Dataset):
                    raise ValueError(f"{where}: /{gname}/{dname} must be a dataset")
                if d.external or d.is_virtual:
                    raise ValueError(
                        f"{where}: /{gname}/{dname} uses external or virtual storage: refused"
                    )
                frames._check_declared(where, gname, dname, d.shape, d.dtype.kind)
                nbytes = int(np.prod(d.shape, dtype=np.float64) * d.dtype.itemsize)
                if nbytes > frames.MAX_DATASET_BYTES:
                    raise ValueError(
                        f"{where}: /{gname}/{dname}: declares {nbytes} bytes (shape "
                        f"{d.shape}): must be <= {frames.MAX_DATASET_BYTES}"
                    )
                if n is not None and d.shape[0] != n:
                    raise ValueError(
                        f"{where}: /{gname}/{dname}: {d.shape[0]} samples: must match the "
                        f"other datasets of /{gname} ({n})"
                    )
                n = d.shape[0]
            if declared.get(gname) != n:
                raise ValueError(
                    f"{where}: /{gname}: {n} samples but the completion mark n_samples "
                    f"says {declared.get(gname)!r}"
                )
            plan[gname] = list(g)
        streams = {}
        for gname, names in plan.items():
            g = f[gname]
            try:
                streams[gname] = frames.Stream(
                    g["time"][()], {k: g[k][()] for k in names if k != "time"}
                )
            except ValueError as e:
                raise ValueError(f"{where}: /{gname}: {e}") from None
    try:
        return frames.Recording(got_kind, streams, meta)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
