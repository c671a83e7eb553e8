"""HDF5 reading and writing of the session format of :mod:`ccrobot.frames` (private).

Use :func:`ccrobot.frames.read_recording` and :func:`ccrobot.frames.write_recording`; the
format, the schema and the limits (``MAX_DATASET_BYTES``, ...) are defined in
:mod:`ccrobot.frames` and looked up there at call time (``frames`` imports this module, so it
is not imported here at import time).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from ccrobot.files import atomic_path
from ccrobot.hdf5 import open_hdf5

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



def _json_object_attr(h, name: str, default: str, where: str) -> dict:
    """The root attribute ``name`` of an open file, parsed as a JSON object (``default`` when
    it is absent); a clear error naming the file and the attribute otherwise."""
    try:
        value = json.loads(h.attr(name) or default)
        if not isinstance(value, dict):
            raise ValueError("not an object")
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: root attribute {name} is not JSON (or not an object: {e})") from None
    return value

def read_recording(
    path: str | Path, *, kind: str | None = None, allow_incomplete: bool = False
) -> Recording:
    """Read and validate a session file; nothing is read before its declared shape passed.

    Every byte goes through the guarded reader :func:`ccrobot.hdf5.open_hdf5` (links,
    external storage, virtual datasets, unknown filters refused; every read backed by
    stored bytes and within a budget).

    Parameters
    ----------
    path : str or Path
    kind : str, optional
        Demand this ``kind`` attribute.
    allow_incomplete : bool
        Also read a file whose writer marked it unfinished (root attribute ``complete`` =
        False, as a runtime log has until it is closed): every stream is cut to the rows
        all its datasets hold, streams without a row are dropped, and ``meta["complete"]``
        is False. A file without any mark is refused either way.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not HDF5, wrong or missing ``format``/``format_version``/``kind``, a link or external
        storage, an unknown stream or dataset, a shape, dtype or sample count outside the
        schema; the message names the file, the group, the dataset, the value and the range.
    """
    from ccrobot import frames

    path = Path(path)
    where = f"session file {str(path)!r}"
    with open_hdf5(path, what="session file", budget_bytes=frames.MAX_DATASET_BYTES) as h:
        fmt = h.attr("format")
        if fmt != frames.FORMAT:
            got = "no 'format' attribute" if fmt is None else f"format = {fmt!r}"
            raise ValueError(f"{where}: {got}: must be {frames.FORMAT!r}")
        ver = h.attr("format_version")
        if ver != frames.FORMAT_VERSION:
            raise ValueError(
                f"{where}: format_version {ver!r} is not supported (this ccrobot reads "
                f"{frames.FORMAT_VERSION})"
            )
        got_kind = h.attr("kind")
        if not isinstance(got_kind, str) or (kind is not None and got_kind != kind):
            raise ValueError(f"{where}: kind = {got_kind!r}: must be {kind or 'a string'!r}")
        meta = _json_object_attr(h, "meta", "{}", where)
        complete = h.complete
        if complete is None or (complete is False and not allow_incomplete):
            raise ValueError(
                f"{where}: no completion mark (root attribute complete = True is "
                f"{'missing' if complete is None else 'False'}): the file was not "
                "written to the end (interrupted?) and is refused"
                + (f"; an incomplete runtime log: `ccrobot recover {path} -o FIXED.h5` "
                   "makes a complete one up to its last flush"
                   if got_kind == "runtime_log" and complete is False else "")
            )  # fmt: skip
        declared: dict = {}
        if complete:
            declared = _json_object_attr(h, "n_samples", "", where)
        plan: dict[str, tuple[list[str], int]] = {}
        for gname in h.names():
            if gname not in frames.SCHEMA:
                raise ValueError(
                    f"{where}: /{gname}: unknown stream; allowed: {', '.join(frames.SCHEMA)}"
                )
            if not h.is_group(gname):
                raise ValueError(f"{where}: /{gname} must be a group (a stream)")
            names = h.names(gname)
            if "time" not in names:
                raise ValueError(f"{where}: /{gname}/time: missing")
            rows = []
            for dname in names:
                info = h.dataset(f"{gname}/{dname}")
                frames._check_declared(where, gname, dname, info.shape, info.dtype.kind)
                if complete:
                    h.check_read(f"{gname}/{dname}")
                rows.append(info.shape[0])
            if complete:
                n = rows[0]
                for dname, r in zip(names, rows, strict=True):
                    if r != n:
                        raise ValueError(
                            f"{where}: /{gname}/{dname}: {r} samples: must match the "
                            f"other datasets of /{gname} ({n})"
                        )
                if declared.get(gname) != n:
                    raise ValueError(
                        f"{where}: /{gname}: {n} samples but the completion mark n_samples "
                        f"says {declared.get(gname)!r}"
                    )
            else:
                n = min(rows)  # data first, time last: every dataset holds these rows
                if n == 0:
                    continue
                for dname in names:
                    h.check_read(f"{gname}/{dname}", n)
            plan[gname] = (names, n)
        streams = {}
        for gname, (names, n) in plan.items():
            data = {k: h.read(f"{gname}/{k}", n) for k in names}
            try:
                streams[gname] = frames.Stream(data.pop("time"), data)
            except ValueError as e:
                raise ValueError(f"{where}: /{gname}: {e}") from None
    if not complete:
        meta["complete"] = False
    try:
        return frames.Recording(got_kind, streams, meta)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
