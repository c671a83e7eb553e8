"""The ``replay`` backend: a recorded session (a runtime log or a twin session) as a live source.

One :class:`~ccrobot.runtime.backend.Reading` per sample of the clock stream (``gauges``
when present), sample-and-hold for the other streams, at the recorded speed (``speed=1``),
any multiple of it, or as fast as the loop takes them (``speed=None``; the backend clock is
then the recorded time). Runtime logs are read with :func:`ccrobot.runtime.log.read_log`, so
an incomplete log (its writer was killed) replays up to its last flush.

The rows are walked with precomputed sample-and-hold indices (no per-frame search), which
keeps the replay well above real time.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ccrobot.frames import Frame, Recording
from ccrobot.runtime.backend import Backend, Reading

__all__ = ["ReplayBackend", "is_runtime_log"]

_SOURCES = ("gauges", "encoder", "ft")


class ReplayBackend(Backend):
    """Replay a :class:`~ccrobot.frames.Recording` or a session file.

    Parameters
    ----------
    recording : Recording or path
        A runtime log, a twin session or any session-format file with a ``gauges`` stream.
    speed : float or None
        1.0 = recorded speed, 2.0 = twice as fast, None = as fast as possible.
    clock_stream : str
        The stream that paces the readings (default ``"gauges"``).
    """

    def __init__(self, recording, *, speed: float | None = None, clock_stream: str = "gauges"):
        if not isinstance(recording, Recording):
            from ccrobot.runtime.log import read_log

            path = Path(recording)
            self.source = str(path)
            recording = read_log(path) if is_runtime_log(path) else _read_any(path)
        else:
            self.source = "<recording>"
        if clock_stream not in recording.streams:
            raise ValueError(
                f"clock_stream = {clock_stream!r}: not a stream of the recording "
                f"({', '.join(recording.streams)})"
            )
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r}: must be > 0 or None (as fast as possible)")
        self.recording = recording
        self.speed = speed
        self.realtime = speed is not None
        self.sources = tuple(s for s in _SOURCES if s in recording.streams)
        self.robot = recording.meta.get("robot")
        kt = recording.meta.get("known_tension_N") or recording.meta.get("pretension_N")
        if kt is not None:
            self.known_tension = np.broadcast_to(np.asarray(kt, dtype=float), (8,)).copy()
        self.complete = bool(recording.meta.get("complete", True))
        self._times = recording[clock_stream].time
        self._idx = {
            n: np.searchsorted(recording[n].time, self._times, side="right") - 1
            for n in recording.streams
        }
        self._k = 0
        self._host0: float | None = None
        self.setpoints = np.zeros(4)
        self.safe_state = False

    @property
    def live(self) -> bool:
        return False  # offline at any speed: nothing to protect, every check on sample time

    def __len__(self) -> int:
        return int(self._times.size)

    def open(self) -> ReplayBackend:
        self._host0 = time.monotonic()
        return self

    def clock(self) -> float:
        t0 = float(self._times[0])
        if self.realtime:
            return t0 + (time.monotonic() - (self._host0 or time.monotonic())) * self.speed
        return float(self._times[max(self._k - 1, 0)])

    def read(self) -> Reading:
        k = self._k
        if k >= self._times.size:
            raise StopIteration
        t = float(self._times[k])
        if self.realtime and k == 0:
            # pace from the first read, not from open: whatever the caller does in between
            # (the loop's garbage collection and freeze: up to 0.5 s) is not caught up
            self._host0 = time.monotonic()
        if self.realtime:
            due = self._host0 + (t - self._times[0]) / self.speed - time.monotonic()
            if due > 0:
                time.sleep(due)
        t_avail = time.perf_counter()
        self._k += 1
        rec = self.recording
        stamps, kw, new = {}, {}, {}
        for n in self.sources:
            i = int(self._idx[n][k])
            s = rec[n]
            stamps[n] = float(s.time[i]) if i >= 0 else math.nan
            prev = int(self._idx[n][k - 1]) if k > 0 else -1
            new[n] = i - prev if i >= 0 else 0
            if i < 0:
                continue
            d = s.data
            if n == "gauges":
                if "counts" in d:
                    kw["gauge_counts"] = d["counts"][i]
                    kw["gauge_status"] = d["status"][i] if "status" in d else None
                if "tension" in d:
                    kw["tension"] = d["tension"][i]
                if "known_state" in d:
                    kw["known_state"] = bool(d["known_state"][i])
            elif n == "encoder":
                kw["capstan_travel"] = d["capstan_travel"][i]
            elif n == "ft":
                kw["wrench"] = d["wrench"][i]
                if "saturated" in d:
                    kw["wrench_saturated"] = d["saturated"][i]
        if "command" in rec.streams:
            i = int(self._idx["command"][k])
            if i >= 0:
                kw["capstan_travel_command"] = rec["command"]["capstan_travel"][i]
        sat = kw.get("wrench_saturated")
        ft_status = 1 if sat is not None and bool(np.any(sat)) else 0
        return Reading(
            frame=Frame(t, stamps, **kw), t_available=t_avail, new=new, ft_status=ft_status
        )

    def write_setpoints(self, travel) -> bool:
        self.setpoints = np.array(travel, dtype=float)
        return True

    def write_safe_state(self, active: bool, reason: str = "") -> bool:
        self.safe_state = bool(active)
        return True


def is_runtime_log(path) -> bool:
    """Whether ``path`` is an HDF5 file of kind ``runtime_log`` (complete or not)."""
    from ccrobot.hdf5 import open_hdf5

    try:
        with open_hdf5(path) as h:
            return h.attr("kind") == "runtime_log"
    except ValueError:
        return False


def _read_any(path: Path) -> Recording:
    from ccrobot.frames import read_recording

    return read_recording(path)
