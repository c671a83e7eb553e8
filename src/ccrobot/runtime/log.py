"""Crash-safe runtime logs in the common session format (``ccrobot.frames``, kind ``runtime_log``).

:class:`SessionLog` appends rows to chunked, growable HDF5 datasets and flushes them every
``flush_period_s``. The file is written in HDF5's SWMR mode (single writer, multiple
readers): the library orders its writes so that the file on disk is consistent after every
flush, and a process killed at any moment (SIGKILL, power loss of the host) leaves a file
that reads back up to its last flush. ``meta["complete"]`` is False until :meth:`close`;
the safe-state events are in ``meta["safe_state_events"]`` (rewritten at each flush).

Streams (SI; names and units of :data:`ccrobot.frames.SCHEMA`): ``gauges`` (time, counts,
status, tension, known_state), ``encoder`` (time, capstan_travel), ``ft`` (time, wrench, saturated),
``command`` (time, capstan_travel: the setpoints written back), each with its own sample
times (a source's row is written only when it delivered a new sample). The estimate is not
logged yet: the session schema has no ``estimate`` stream (docs/runtime.md, "Not yet").

Reading: :func:`read_log` reads complete and incomplete logs (an incomplete one has
``meta["complete"] is False``). A complete log is also an ordinary session file for
:func:`ccrobot.frames.read_recording`; an incomplete one still carries HDF5's "open for
writing" flag, which a plain open refuses, so read it with :func:`read_log`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ccrobot.frames import FORMAT, FORMAT_VERSION, SCHEMA, Recording, Stream

__all__ = ["KIND", "SessionLog", "read_log"]

KIND = "runtime_log"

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
# The estimate is not logged yet: ccrobot.frames.SCHEMA has no "estimate" stream. When it
# has one (T_base_tip, valid, status), it goes here and in loop._log_reading.


class SessionLog:
    """Append-only runtime log, flushed every ``flush_period_s`` (see the module notes).

    Parameters
    ----------
    path : str or Path
    meta : dict
        JSON metadata (backend, robot, rig, ...); ``complete`` and ``safe_state_events``
        are added.
    flush_period_s : float
        Rows reach the disk at most this long after they were appended, s.
    chunk_rows : int
        HDF5 chunk length (rows).
    clock : callable
        Host clock for the flush period (``time.monotonic``).
    """

    def __init__(
        self,
        path,
        meta: dict | None = None,
        *,
        flush_period_s: float = 0.25,
        chunk_rows: int = 1024,
        clock=time.monotonic,
    ):
        import h5py

        if not 0.001 <= flush_period_s <= 3600:
            raise ValueError(f"flush_period_s = {flush_period_s!r}: must be in [0.001, 3600] s")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.meta = dict(meta or {})
        self.meta["complete"] = False
        self.meta["safe_state_events"] = []
        self.flush_period = float(flush_period_s)
        self._clock = clock
        f = h5py.File(self.path, "w", libver="latest")
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["kind"] = KIND
        # room for the events: SWMR rewrites the attribute in place (fixed-size string)
        f.attrs["meta"] = self._meta_text()
        f.attrs["complete"] = False  # the completion mark, set True by close()
        self._ds = {}
        self._buf: dict[str, dict[str, list]] = {}
        self._last_time = {}
        for stream, names in _LAYOUT.items():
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
            self._buf[stream] = {k: [] for k in self._ds[stream]}
            self._last_time[stream] = -np.inf
        f.swmr_mode = True
        self._f = f
        self._meta_dirty = False
        self._last_flush = clock()
        self.rows_flushed = dict.fromkeys(_LAYOUT, 0)
        self.flushes = 0

    def _meta_text(self) -> str:
        return json.dumps(self.meta)

    # -- writing -----------------------------------------------------------------------------
    def append(self, stream: str, t: float, **values) -> bool:
        """Append one row to ``stream`` at time ``t`` [s]; a row not later than the stream's
        last is skipped (a source that delivered nothing new). Returns whether it was kept."""
        if t <= self._last_time[stream]:
            return False
        self._last_time[stream] = t
        buf = self._buf[stream]
        buf["time"].append(t)
        for name in _LAYOUT[stream]:
            buf[name].append(values[name])
        return True

    def event(self, record: dict) -> None:
        """A safe-state event (JSON-able), written with the next flush."""
        self.meta["safe_state_events"].append(record)
        self._meta_dirty = True

    def maybe_flush(self) -> bool:
        """Flush when ``flush_period_s`` has passed since the last flush."""
        if self._clock() - self._last_flush >= self.flush_period:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Write the buffered rows and flush the file (consistent on disk afterwards)."""
        for stream, buf in self._buf.items():
            n_new = len(buf["time"])
            if not n_new:
                continue
            n0 = self.rows_flushed[stream]
            # data first, time last: a reader sizes a stream by its shortest dataset
            for name in [*_LAYOUT[stream], "time"]:
                d = self._ds[stream][name]
                rows = np.asarray(buf[name], dtype=d.dtype)
                d.resize(n0 + n_new, axis=0)
                d[n0:] = rows
                buf[name].clear()
            self.rows_flushed[stream] = n0 + n_new
        if self._meta_dirty:
            self._f.attrs["meta"] = self._meta_text()
            self._meta_dirty = False
        self._f.flush()
        self._last_flush = self._clock()
        self.flushes += 1

    def close(self, extra_meta: dict | None = None) -> Path:
        """Flush, mark the log complete (with ``extra_meta``, e.g. the loop statistics)."""
        import h5py

        if self._f is None:
            return self.path
        self.flush()
        self._f.close()
        self._f = None
        self.meta.update(extra_meta or {})
        self.meta["complete"] = True
        with h5py.File(self.path, "r+") as f:
            f.attrs["meta"] = self._meta_text()
            for name in [g for g in f if f[g]["time"].shape[0] == 0]:
                del f[name]  # a source that never delivered: no stream (n >= 1 per stream)
            f.flush()
            # the session format's completion mark, last (ccrobot.frames.write_recording)
            f.attrs["n_samples"] = json.dumps({g: int(f[g]["time"].shape[0]) for g in f})
            f.attrs["complete"] = True
        return self.path

    def __enter__(self) -> SessionLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path) -> Recording:
    """A runtime log as a :class:`ccrobot.frames.Recording`, complete or not.

    An incomplete log (its writer was killed) is read up to its last flush: every stream
    is cut to the rows all its datasets hold; ``meta["complete"]`` is False. Validated by
    :class:`ccrobot.frames.Recording` (schema, shapes, dtypes, increasing times).
    """
    import h5py

    from ccrobot.frames import read_recording

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"runtime log {str(path)!r} does not exist")
    try:
        return read_recording(path, kind=KIND)
    except ValueError as e:
        text = str(e)
        if not any(k in text for k in ("already open for write", "consistency", "completion")):
            raise
    where = f"runtime log {str(path)!r}"
    with h5py.File(path, "r", swmr=True) as f:
        if f.attrs.get("format") != FORMAT or f.attrs.get("kind") != KIND:
            raise ValueError(f"{where}: not a {FORMAT} file of kind {KIND!r}")
        meta = json.loads(f.attrs["meta"])
        streams = {}
        for name in f:
            if name not in SCHEMA:
                raise ValueError(f"{where}: /{name}: unknown stream")
            g = f[name]
            keys = [k for k in g if isinstance(g.get(k, getlink=True), h5py.HardLink)]
            n = min(g[k].shape[0] for k in keys)
            if n == 0:
                continue
            data = {k: g[k][:n] for k in keys if k != "time"}
            streams[name] = Stream(g["time"][:n], data)
    try:
        return Recording(KIND, streams, meta)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
