"""Crash-safe runtime logs in the common session format (``ccrobot.frames``, kind ``runtime_log``).

:class:`SessionLog` appends rows to chunked, growable HDF5 datasets and flushes them every
``flush_period_s``. The file is written in HDF5's SWMR mode (single writer, multiple
readers): the library orders its writes so that the file on disk is consistent after every
flush, and a process killed at any moment (SIGKILL, power loss of the host) leaves a file
that reads back up to its last flush. ``meta["complete"]`` is False until :meth:`close`;
the safe-state events are in ``meta["safe_state_events"]`` and the run's phases (taring,
running, safe_state: :class:`ccrobot.runtime.lifecycle.Phase`) in ``meta["phases"]``
(rewritten at each flush).

Streams (SI; names and units of :data:`ccrobot.frames.SCHEMA`): ``gauges`` (time, counts,
status, tension, known_state), ``encoder`` (time, capstan_travel), ``ft`` (time, wrench, saturated),
``command`` (time, capstan_travel: the setpoints written back), each with its own sample
times (a source's row is written only when it delivered a new sample), and ``estimate``
(every field of ``SCHEMA["estimate"]``: force, force_std, s, s_low, s_high, theta, contact,
observable, T_base_tip, status, valid, residual_force, force_cov; one row per estimate)
when the session schema declares that stream.

The loop thread only copies rows into preallocated arrays; a writer thread does the HDF5
work (a bounded queue of batches between them), so a flush never stalls the loop.

The log is written to ``<path>.partial`` (:func:`partial_path_of`) and renamed to ``path``
by :meth:`SessionLog.close` once complete, so an existing ``path`` (``--log X --force``) is
kept until the new log is whole; a killed run leaves ``X.partial``, which
:func:`recover_log` (``ccrobot recover X.partial -o FIXED.h5``) turns into a complete log,
and which a new log of the same name refuses to overwrite without ``replace_partial``.

Reading: :func:`read_log` reads complete and incomplete logs (an incomplete one has
``meta["complete"] is False``): the root attribute ``complete`` is False from the start and
True once :meth:`SessionLog.close` wrote the counts. A complete log is also an ordinary
session file for :func:`ccrobot.frames.read_recording`; an incomplete one is read by
``read_recording(..., allow_incomplete=True)``, behind the same guards.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from pathlib import Path

import numpy as np

from ccrobot.frames import FORMAT, FORMAT_VERSION, SCHEMA, Recording

__all__ = [
    "KIND",
    "PARTIAL_SUFFIX",
    "SessionLog",
    "log_layout",
    "partial_path_of",
    "read_log",
    "recover_log",
]

KIND = "runtime_log"
#: A log is written under ``<name>.partial`` and renamed to ``<name>`` once complete.
PARTIAL_SUFFIX = ".partial"

# stream -> dataset -> (trailing shape, dtype); the rows the loop writes
_LAYOUT = {
    "gauges": {
        "counts": ((8,), np.float64),
        "status": ((8,), np.uint16),
        "tension": ((8,), np.float64),
        "known_state": ((), np.bool_),
    },
    "encoder": {"capstan_travel": ((4,), np.float64)},
    "ft": {"wrench": ((6,), np.float64), "saturated": ((6,), np.bool_)},
    "command": {"capstan_travel": ((4,), np.float64)},
}
#: numpy dtype of a dataset by its :class:`ccrobot.frames.Spec` kinds
_DTYPE_OF_KINDS = {"f": np.float64, "b": np.bool_, "iu": np.int32, "i": np.int32}


def _layout_from_schema(stream: str) -> dict:
    """stream's datasets -> (trailing shape, dtype), every field :data:`ccrobot.frames.SCHEMA`
    declares (the one field list: the log writes what the schema names)."""
    out = {}
    for name, spec in SCHEMA[stream].items():
        if not all(isinstance(n, int) for n in spec.tail):
            raise ValueError(f"SCHEMA[{stream!r}][{name!r}]: a fixed trailing shape is needed")
        out[name] = (tuple(spec.tail), _DTYPE_OF_KINDS[spec.kinds])
    return out


def log_layout() -> dict:
    """Streams and datasets a :class:`SessionLog` writes: :data:`_LAYOUT`, plus the
    ``estimate`` stream, every field :data:`ccrobot.frames.SCHEMA` declares for it (the
    contact estimator's ``ContactEstimate.as_row``)."""
    layout = dict(_LAYOUT)
    if "estimate" in SCHEMA:
        layout["estimate"] = _layout_from_schema("estimate")
    return layout


class _Rows:
    """Preallocated rows of every stream, filled by the loop thread, written by the writer."""

    __slots__ = ("arrays", "n")

    def __init__(self, layout: dict, cap: int):
        self.arrays = {
            stream: {"time": np.empty(cap), **{k: np.empty((cap, *tail), dt)
                                             for k, (tail, dt) in names.items()}}
            for stream, names in layout.items()
        }  # fmt: skip
        self.n = dict.fromkeys(layout, 0)

    def grow(self, stream: str) -> None:
        a = self.arrays[stream]
        for k, v in a.items():
            a[k] = np.concatenate([v, np.empty_like(v)])

    def capacity(self, stream: str) -> int:
        return self.arrays[stream]["time"].shape[0]

    def empty(self) -> bool:
        return not any(self.n.values())


class SessionLog:
    """Append-only runtime log, flushed every ``flush_period_s`` (see the module notes).

    The loop thread only copies each row into preallocated arrays (:meth:`append`) and, once
    a period, hands the filled arrays to a **writer thread** (:meth:`maybe_flush`), which
    writes them to HDF5 and flushes the file: the loop never waits for the disk. At most
    ``n_buffers`` batches are in flight (a bounded queue); when the writer is behind, the
    loop keeps filling its current batch (growing it) up to ``max_buffer_rows`` rows per
    stream; beyond that rows are dropped and counted (:attr:`rows_dropped`, in the meta at
    close) - never a blocked loop, never a silent loss.

    Parameters
    ----------
    path : str or Path
    meta : dict
        JSON metadata (backend, robot, rig, ...); ``complete`` and ``safe_state_events``
        are added.
    flush_period_s : float
        Rows reach the disk about this long after they were appended, s (plus the writer's
        time: a few ms).
    chunk_rows : int
        HDF5 chunk length (rows).
    clock : callable
        Host clock for the flush period (``time.monotonic``).
    threaded : bool
        Write in a writer thread (default). False: :meth:`maybe_flush` writes inline.
    n_buffers : int
        Batches in the queue to the writer (the bound).
    max_buffer_rows : int
        Rows per stream the loop may hold while the writer is behind.
    """

    def __init__(
        self,
        path,
        meta: dict | None = None,
        *,
        flush_period_s: float = 0.25,
        chunk_rows: int = 1024,
        clock=time.monotonic,
        threaded: bool = True,
        n_buffers: int = 3,
        max_buffer_rows: int = 600_000,
        replace_partial: bool = False,
    ):
        import h5py

        if not 0.001 <= flush_period_s <= 3600:
            raise ValueError(f"flush_period_s = {flush_period_s!r}: must be in [0.001, 3600] s")
        if not (isinstance(n_buffers, int) and 2 <= n_buffers <= 64):
            raise ValueError(f"n_buffers = {n_buffers!r}: must be an integer in [2, 64]")
        self.path = Path(path)
        self.partial_path = partial_path_of(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.partial_path.exists() and not replace_partial:
            raise FileExistsError(
                f"{str(self.partial_path)!r}: the log of a run that did not finish; recover "
                f"it with `ccrobot recover {self.partial_path} -o FIXED.h5`, or replace it "
                "(--force)"
            )
        self.meta = dict(meta or {})
        self.meta["complete"] = False
        self.meta["safe_state_events"] = []
        self.meta["phases"] = []
        self.flush_period = float(flush_period_s)
        self._clock = clock
        self.layout = log_layout()
        f = h5py.File(self.partial_path, "w", libver="latest")
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["kind"] = KIND
        # room for the events: SWMR rewrites the attribute in place (fixed-size string)
        f.attrs["meta"] = self._meta_text()
        f.attrs["complete"] = False  # the completion mark, set True by close()
        self._ds = {}
        self._last_time = {}
        for stream, names in self.layout.items():
            g = f.create_group(stream)
            d = g.create_dataset(
                "time", (0,), maxshape=(None,), chunks=(chunk_rows,), dtype=np.float64
            )
            d.attrs["unit"] = "s"
            self._ds[stream] = {"time": d}
            for name, (tail, dtype) in names.items():
                d = g.create_dataset(
                    name,
                    (0, *tail),
                    maxshape=(None, *tail),
                    chunks=(chunk_rows, *tail),
                    dtype=dtype,
                )
                d.attrs["unit"] = SCHEMA[stream][name].unit
                self._ds[stream][name] = d
            self._last_time[stream] = -np.inf
        f.swmr_mode = True
        self._f = f
        self._meta_dirty = False
        self._last_flush = clock()
        self.rows_flushed = dict.fromkeys(self.layout, 0)
        self.rows_dropped = dict.fromkeys(self.layout, 0)
        self.flushes = 0
        self.max_buffer_rows = int(max_buffer_rows)
        cap = max(256, int(2.5 * 1000 * self.flush_period))  # 2.5 periods of a 1 kHz source
        cap = min(cap, 1 << 16)
        self._rows = _Rows(self.layout, cap)
        self._free: queue.SimpleQueue = queue.SimpleQueue()
        for _ in range(n_buffers - 1):
            self._free.put(_Rows(self.layout, cap))
        self.error: BaseException | None = None
        self._error_raised = False
        self._q: queue.Queue | None = None
        self._writer: threading.Thread | None = None
        if threaded:
            self._q = queue.Queue(maxsize=n_buffers)
            self._writer = threading.Thread(target=self._write_loop, name="log-writer", daemon=True)
            self._writer.start()

    def _meta_text(self) -> str:
        return json.dumps(self.meta)

    # -- the loop thread -----------------------------------------------------------------
    def append(self, stream: str, t: float, **values) -> bool:
        """Append one row to ``stream`` at time ``t`` [s]; a row not later than the stream's
        last is skipped (a source that delivered nothing new). Returns whether it was kept."""
        if t <= self._last_time[stream]:
            return False
        self._last_time[stream] = t
        rows = self._rows
        i = rows.n[stream]
        if i == rows.capacity(stream):
            if i >= self.max_buffer_rows:  # the writer is stuck: count, never block
                self.rows_dropped[stream] += 1
                return False
            rows.grow(stream)
        a = rows.arrays[stream]
        a["time"][i] = t
        for name in self.layout[stream]:
            a[name][i] = values[name]
        rows.n[stream] = i + 1
        return True

    def event(self, record: dict) -> None:
        """A safe-state event (JSON-able), written with the next flush."""
        self.meta["safe_state_events"].append(record)
        self._meta_dirty = True

    def phase(self, record: dict) -> None:
        """A change of the run's phase (``{"phase", "time_s"}``), written with the next flush."""
        self.meta["phases"].append(record)
        self._meta_dirty = True

    def maybe_flush(self) -> bool:
        """Hand the rows to the writer when ``flush_period_s`` has passed since the last
        hand-over (never waits for the disk). Raises ``OSError`` once if the writer failed."""
        self._raise_writer_error()
        if self._clock() - self._last_flush >= self.flush_period:
            return self.flush(wait=False)
        return False

    def flush(self, wait: bool = True) -> bool:
        """Hand the buffered rows to the writer; with ``wait`` (default) return once they
        and the file are on disk (consistent), else at once. Returns whether rows were
        handed over (False: the writer is behind and has no free batch; they go with the
        next hand-over)."""
        self._last_flush = self._clock()
        meta = None
        if self._meta_dirty:
            meta, self._meta_dirty = self._meta_text(), False
        if self._q is None:
            self._write(self._rows, meta)
            return True
        try:
            fresh = self._free.get(block=wait)
        except queue.Empty:
            if meta is not None:
                self._meta_dirty = True
            return False
        batch, self._rows = self._rows, fresh
        self._q.put((batch, meta))  # never full: at most n_buffers batches exist
        if wait:
            self._q.join()
            self._raise_writer_error()
        return True

    def _raise_writer_error(self) -> None:
        if self.error is not None and not self._error_raised:
            self._error_raised = True
            raise OSError(f"runtime log {str(self.path)!r}: write failed: {self.error}")

    # -- the writer thread ---------------------------------------------------------------
    def _write_loop(self) -> None:
        while True:
            item = self._q.get()
            try:
                if item is None:
                    return
                batch, meta = item
                if self.error is None:
                    try:
                        self._write(batch, meta)
                    except Exception as e:  # noqa: BLE001 - reported to the loop thread
                        self.error = e
                for k in batch.n:
                    batch.n[k] = 0
                self._free.put(batch)
            finally:
                self._q.task_done()

    def _write(self, rows: _Rows, meta: str | None) -> None:
        """Write ``rows`` and ``meta`` and flush the file (consistent on disk afterwards)."""
        for stream, n_new in rows.n.items():
            if not n_new:
                continue
            n0 = self.rows_flushed[stream]
            a = rows.arrays[stream]
            # data first, time last: a reader sizes a stream by its shortest dataset
            for name in [*self.layout[stream], "time"]:
                d = self._ds[stream][name]
                d.resize(n0 + n_new, axis=0)
                d[n0:] = a[name][:n_new]
            self.rows_flushed[stream] = n0 + n_new
        if meta is not None:
            self._f.attrs["meta"] = meta
        self._f.flush()
        if rows is self._rows:
            for k in rows.n:
                rows.n[k] = 0
        self.flushes += 1
        self._flushed()

    def _flushed(self) -> None:
        """Called after each flush reached the file (a hook for tests)."""

    def close(self, extra_meta: dict | None = None) -> Path:
        """Flush, stop the writer, mark the log complete (with ``extra_meta``, e.g. the loop
        statistics and :attr:`rows_dropped` when any)."""
        import h5py

        if self._f is None:
            return self.path
        try:
            self.flush(wait=True)
        finally:
            if self._q is not None:
                self._q.put(None)
                self._writer.join()
                self._q = None
            self._f.close()
            self._f = None
        self._raise_writer_error()
        self.meta.update(extra_meta or {})
        if any(self.rows_dropped.values()):
            self.meta["rows_dropped"] = dict(self.rows_dropped)
        self.meta["complete"] = True
        with h5py.File(self.partial_path, "r+") as f:
            f.attrs["meta"] = self._meta_text()
            for name in [g for g in f if f[g]["time"].shape[0] == 0]:
                del f[name]  # a source that never delivered: no stream (n >= 1 per stream)
            f.flush()
            # the session format's completion mark, last (ccrobot.frames.write_recording)
            f.attrs["n_samples"] = json.dumps({g: int(f[g]["time"].shape[0]) for g in f})
            f.attrs["complete"] = True
        _durable_replace(self.partial_path, self.path)  # the old log stays until now
        return self.path

    def __enter__(self) -> SessionLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def partial_path_of(path) -> Path:
    """Where the log for ``path`` is written until it is complete: ``<path>.partial`` in the
    same folder (renamed to ``path`` at close; left behind by a killed run)."""
    path = Path(path)
    return path.with_name(path.name + PARTIAL_SUFFIX)


def _durable_replace(src: Path, dst: Path) -> None:
    """``src`` fsynced and renamed over ``dst`` (atomic on POSIX), the folder fsynced."""
    import os

    fd = os.open(src, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(src, dst)
    try:
        dfd = os.open(dst.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def recover_log(path, out) -> Path:
    """A complete runtime log at ``out`` from the incomplete one at ``path`` (a killed run's
    ``<log>.partial``): every stream cut to its last flush, ``meta["recovered_from"]`` and
    ``meta["complete"]`` True; written atomically. ``ccrobot recover`` calls it."""
    from ccrobot.frames import Recording, write_recording

    rec = read_log(path)
    if rec.meta.get("complete") is True:
        raise ValueError(f"{str(path)!r}: a complete log: nothing to recover")
    meta = {**rec.meta, "complete": True, "recovered_from": str(path)}
    return write_recording(Recording(rec.kind, dict(rec.streams), meta), out)


def read_log(path) -> Recording:
    """A runtime log as a :class:`ccrobot.frames.Recording`, complete or not.

    An incomplete log (its writer was killed: the root attribute ``complete`` is still
    False) is read up to its last flush: every stream is cut to the rows all its datasets
    hold; ``meta["complete"]`` is False. Read by :func:`ccrobot.frames.read_recording`
    (the guarded reader, the same guards for complete and incomplete logs) and validated by
    :class:`ccrobot.frames.Recording` (schema, shapes, dtypes, increasing times).
    """
    from ccrobot.frames import read_recording

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"runtime log {str(path)!r} does not exist")
    return read_recording(path, kind=KIND, allow_incomplete=True)
