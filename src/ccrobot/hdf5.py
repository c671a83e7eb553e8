"""The one guarded HDF5 reader: every HDF5 file ccrobot reads is opened through :func:`open_hdf5`.

An HDF5 file describes its own data: shapes, storage, filters, links. A crafted file can
declare a dataset of terabytes in a few kilobytes, point a dataset at the bytes of another
file (external storage) or at other datasets (virtual datasets), or link to other files.
:class:`HDF5Reader` refuses all of that **before it reads a byte of data**:

- the path must be a regular file (not a folder, a pipe or a device) of at most
  :data:`MAX_FILE_BYTES`;
- only hard links: soft links and external links are refused;
- datasets only with their own storage: external storage and virtual datasets are refused;
- only numeric and boolean datasets; only the filters ccrobot writes (:data:`FILTERS`);
- a read of ``b`` bytes needs stored bytes behind it: ``b <= MAX_EXPANSION * stored +
  one chunk`` for a compressed dataset (deflate cannot expand more than ~1032 times),
  ``b <= stored + one chunk`` for an uncompressed one; the stored bytes of all datasets
  together cannot exceed the file's size; every read is at most :data:`MAX_READ_BYTES` and
  all reads of one open file together at most ``budget_bytes``;
- attributes are read only when at most :data:`MAX_ATTR_BYTES`.

Every refusal is a ``ValueError`` naming the file, the object and the value; a missing file
is a ``FileNotFoundError``.

Files are opened in HDF5's SWMR read mode, so a file whose writer is still running, or was
killed (a runtime log), opens like any other. Whether a file was written to the end is told
by its explicit completion mark (:attr:`HDF5Reader.complete`, the root attribute
``complete``), never by an error.

>>> import tempfile, pathlib, h5py, numpy as np
>>> p = pathlib.Path(tempfile.mkdtemp()) / "a.h5"
>>> with h5py.File(p, "w") as f:
...     f["x"] = np.arange(3.0)
...     f.attrs["complete"] = True
>>> with open_hdf5(p) as h:
...     h.names(), h.read("x").tolist(), h.complete
(['x'], [0.0, 1.0, 2.0], True)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccrobot.files import check_regular_file

__all__ = [
    "FILTERS",
    "MAX_ATTR_BYTES",
    "MAX_EXPANSION",
    "MAX_FILE_BYTES",
    "MAX_READ_BYTES",
    "DatasetInfo",
    "HDF5Reader",
    "open_hdf5",
]

#: Largest HDF5 file opened, bytes.
MAX_FILE_BYTES = 1 << 40
#: Largest single dataset read, bytes (also the default budget of one open file).
MAX_READ_BYTES = 8 << 30
#: Largest attribute read, bytes.
MAX_ATTR_BYTES = 16 << 20
#: Largest ratio of data bytes to stored bytes of a compressed dataset (deflate's limit is
#: ~1032:1, LZF's ~88:1).
MAX_EXPANSION = 1040
#: Filters a dataset may use (what ccrobot and h5py write).
FILTERS = frozenset({"gzip", "shuffle", "fletcher32", "lzf"})
_EXPANDING = frozenset({"gzip", "lzf"})


@dataclass(frozen=True)
class DatasetInfo:
    """What a dataset declares, read from its header only.

    Attributes
    ----------
    name : str
        Its path in the file (``"gauges/time"``).
    shape : tuple of int
    dtype : numpy.dtype
    stored_bytes : int
        Bytes of data the file holds for it (after compression).
    chunk_bytes : int
        Bytes of one chunk (0 for contiguous storage).
    compressed : bool
        Uses a compressing filter.
    """

    name: str
    shape: tuple
    dtype: np.dtype
    stored_bytes: int
    chunk_bytes: int
    compressed: bool

    def bytes_for(self, rows: int | None = None) -> int:
        """Bytes of the first ``rows`` rows (all rows when None) once read."""
        n = self.shape[0] if rows is None or not self.shape else min(rows, self.shape[0])
        tail = float(np.prod(self.shape[1:], dtype=np.float64)) if self.shape else 1.0
        return int(min(float(n) * tail * self.dtype.itemsize, 2.0**62))


class HDF5Reader:
    """An HDF5 file open for guarded reading (see the module notes); use :func:`open_hdf5`.

    Names are paths relative to the root (``"gauges/time"``; ``""`` or ``"/"`` is the root).
    """

    def __init__(self, path: str | Path, *, what: str = "HDF5 file", budget_bytes: int = 0):
        import h5py

        self.path = Path(path)
        self.where = f"{what} {str(self.path)!r}"
        check_regular_file(self.path, max_bytes=MAX_FILE_BYTES, what=what)
        self.file_bytes = self.path.stat().st_size
        self.budget_bytes = int(budget_bytes) if budget_bytes else MAX_READ_BYTES
        self.bytes_read = 0
        try:
            self._f = h5py.File(self.path, "r", swmr=True)
        except OSError as e:
            raise ValueError(f"{self.where}: not an HDF5 file ({e})") from None
        self._infos: dict[str, DatasetInfo] = {}
        self._stored_total = 0

    # -- the file ---------------------------------------------------------------------
    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None

    def __enter__(self) -> HDF5Reader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def complete(self) -> bool | None:
        """The completion mark: the root attribute ``complete`` (True: written to the end;
        False: the writer marked it unfinished; None: no mark)."""
        v = self.attr("complete")
        return v if isinstance(v, bool) else (None if v is None else False)

    # -- navigation -------------------------------------------------------------------
    def _obj(self, name: str):
        """The object at ``name`` after checking every link on the way is a hard link."""
        import h5py

        obj = self._f
        parts = [p for p in name.strip("/").split("/") if p]
        for i, part in enumerate(parts):
            if not isinstance(obj, h5py.Group) or part not in obj:
                raise ValueError(f"{self.where}: /{'/'.join(parts[: i + 1])}: missing")
            link = obj.get(part, getlink=True)
            if not isinstance(link, h5py.HardLink):
                raise ValueError(
                    f"{self.where}: /{'/'.join(parts[: i + 1])} is a {type(link).__name__}: "
                    "links refused"
                )
            obj = obj[part]
        return obj

    def names(self, group: str = "") -> list[str]:
        """Member names of ``group`` (every one a hard link, else ValueError)."""
        import h5py

        g = self._obj(group)
        if not isinstance(g, h5py.Group):
            raise ValueError(f"{self.where}: /{group.strip('/')} must be a group")
        out = list(g)
        for n in out:
            self._obj(f"{group.strip('/')}/{n}")
        return out

    def is_group(self, name: str) -> bool:
        import h5py

        return isinstance(self._obj(name), h5py.Group)

    def has(self, name: str) -> bool:
        """True when ``name`` exists (as anything; links are judged on access)."""
        try:
            return name.strip("/") in self._f
        except (KeyError, ValueError):
            return False

    # -- attributes -------------------------------------------------------------------
    def attr(self, key: str, default: Any = None, *, of: str = "") -> Any:
        """Attribute ``key`` of ``of`` (the root by default) as a Python value: str for
        strings, bool/int/float for scalars, a list for arrays; ``default`` when absent."""
        obj = self._obj(of)
        if key not in obj.attrs:
            return default
        aid = obj.attrs.get_id(key)
        n = int(np.prod(aid.shape, dtype=np.float64)) if aid.shape else 1
        size = n * max(int(aid.dtype.itemsize), 1)
        if size > MAX_ATTR_BYTES:
            raise ValueError(
                f"{self.where}: attribute {key!r}: {size} bytes: must be at most {MAX_ATTR_BYTES}"
            )
        try:
            v = obj.attrs[key]
        except (OSError, TypeError) as e:
            raise ValueError(f"{self.where}: attribute {key!r} cannot be read ({e})") from None
        if isinstance(v, bytes):
            try:
                return v.decode()
            except UnicodeDecodeError:
                raise ValueError(f"{self.where}: attribute {key!r} is not UTF-8") from None
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
        return v

    # -- datasets ---------------------------------------------------------------------
    def dataset(self, name: str) -> DatasetInfo:
        """What dataset ``name`` declares, after every guard that needs no data."""
        import h5py

        key = name.strip("/")
        if key in self._infos:
            return self._infos[key]
        where = f"{self.where}: /{key}"
        d = self._obj(key)
        if not isinstance(d, h5py.Dataset):
            raise ValueError(f"{where} must be a dataset")
        if d.is_virtual:
            raise ValueError(f"{where} is a virtual dataset: refused")
        if d.external:
            raise ValueError(f"{where} uses external storage (another file's bytes): refused")
        if d.dtype.kind not in "biuf" or d.dtype.subdtype is not None:
            raise ValueError(f"{where}: dtype {d.dtype}: must be a number or a bool")
        filters = set(d._filters)
        unknown = sorted(filters - FILTERS)
        if unknown:
            raise ValueError(f"{where}: filters {unknown} refused; allowed: {sorted(FILTERS)}")
        stored = int(d.id.get_storage_size())
        self._stored_total += stored
        if stored > self.file_bytes or self._stored_total > self.file_bytes:
            raise ValueError(
                f"{where}: declares {self._stored_total} stored bytes in a file of "
                f"{self.file_bytes} bytes: refused"
            )
        chunk = 0
        if d.chunks is not None:
            chunk = int(np.prod(d.chunks, dtype=np.float64)) * d.dtype.itemsize
        info = DatasetInfo(key, tuple(d.shape), d.dtype, stored, chunk, bool(filters & _EXPANDING))
        self._infos[key] = info
        return info

    def check_read(self, name: str, rows: int | None = None) -> DatasetInfo:
        """Refuse a read of the first ``rows`` rows of ``name`` that the file cannot back
        (see the module notes) or that would pass the budget; nothing is read."""
        info = self.dataset(name)
        want = info.bytes_for(rows)
        where = f"{self.where}: /{info.name}"
        backed = (MAX_EXPANSION if info.compressed else 1) * info.stored_bytes + info.chunk_bytes
        if want > backed:
            raise ValueError(
                f"{where}: shape {info.shape} asks for {want} bytes but the file stores "
                f"{info.stored_bytes} for it (a file of {self.file_bytes} bytes): refused"
            )
        if want > MAX_READ_BYTES:
            raise ValueError(
                f"{where}: shape {info.shape} is {want} bytes: must be at most {MAX_READ_BYTES}"
            )
        if self.bytes_read + want > self.budget_bytes:
            raise ValueError(
                f"{where}: reading {want} more bytes passes the budget of "
                f"{self.budget_bytes} bytes for this file ({self.bytes_read} read)"
            )
        return info

    def read(self, name: str, rows: int | None = None) -> np.ndarray:
        """The data of dataset ``name`` (its first ``rows`` rows when given), guarded by
        :meth:`check_read`."""
        info = self.check_read(name, rows)
        d = self._f[info.name]
        try:
            a = d[()] if rows is None or not info.shape else d[: max(int(rows), 0)]
        except (OSError, ValueError, TypeError) as e:
            raise ValueError(f"{self.where}: /{info.name} cannot be read ({e})") from None
        self.bytes_read += int(np.asarray(a).nbytes)
        return np.asarray(a)


def open_hdf5(path: str | Path, *, what: str = "HDF5 file", budget_bytes: int = 0) -> HDF5Reader:
    """Open ``path`` for guarded reading (use as a context manager).

    Parameters
    ----------
    path : str or Path
    what : str
        How messages name the file ("session file", "runtime log").
    budget_bytes : int
        Bytes all reads of this file may return together (0: :data:`MAX_READ_BYTES`).

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not a regular file, too large, or not HDF5.
    """
    return HDF5Reader(path, what=what, budget_bytes=budget_bytes)
