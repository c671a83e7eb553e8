"""The checks on one frame's samples before the contact estimator uses them: a missing,
non-finite, stale or saturated sample, or an implausible gauge tension, is named (status and
detail) instead of estimated (docs/perception.md section 3)."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation.result import EstimateStatus
from ccrobot.frames import Frame

__all__ = ["TENSION_RANGE", "WRENCH_RANGE", "FrameBlock", "frame_inputs"]

#: Default F/T range (ATI Nano17 SI-12-0.12: Fx, Fy 12 N, Fz 17 N, moments 0.12 N m).
WRENCH_RANGE = (12.0, 12.0, 17.0, 0.12, 0.12, 0.12)
#: Cable tensions a gauge can plausibly report [N]: a reading a little below zero is
#: noise, far below is a fault (a cable cannot push); above the upper bound a cable breaks.
TENSION_RANGE = (-0.5, 1000.0)
_AXES = "Fx Fy Fz Mx My Mz".split()


def frame_inputs(frame: Frame, max_age: float, wrench_range: np.ndarray):
    """(tension (8,) [N], travel (4,) [m] (NaN: no encoders), wrench (6,)) of ``frame``, or
    (EstimateStatus, detail) when a sample cannot be used: older than ``max_age`` [s] at
    the frame time, saturated or beyond ``wrench_range`` (6,), missing or not finite."""
    fast = _fast_inputs(frame, max_age, wrench_range)
    if fast is not None:
        return fast
    t = frame.time
    for name, stream in (
        ("wrench", "ft"),
        ("tension", "gauges"),
        ("capstan_travel", "encoder"),
    ):
        v = getattr(frame, name)
        if v is None and name == "capstan_travel":
            continue  # no encoders: the cable-length terms are left out
        if v is None:
            return EstimateStatus.BAD_INPUT, f"no {name} sample"
        if not np.all(np.isfinite(v)):
            return EstimateStatus.BAD_INPUT, f"{name} not finite"
        stamp = frame.stamps.get(stream, t)
        if stamp is not None and math.isfinite(stamp) and t - stamp > max_age:
            return EstimateStatus.STALE, f"{stream} sample {1e3 * (t - stamp):.3g} ms old"
    if frame.wrench_saturated is not None and np.any(frame.wrench_saturated):
        return EstimateStatus.SATURATED, "axes " + ",".join(
            "Fx Fy Fz Mx My Mz".split()[i] for i in np.flatnonzero(frame.wrench_saturated)
        )
    if np.shape(frame.tension) != (8,):
        return EstimateStatus.BAD_INPUT, f"{np.size(frame.tension)} tensions: needs 8"
    w = np.asarray(frame.wrench, dtype=float)
    over = np.flatnonzero(np.abs(w) > wrench_range) if w.shape == (6,) else []
    if len(over):
        i = int(over[0])
        return EstimateStatus.SATURATED, (
            f"{_AXES[i]} = {w[i]:.4g} beyond the F/T range +-{wrench_range[i]:g}"
        )
    tension = np.asarray(frame.tension, dtype=float)
    lo, hi = TENSION_RANGE
    bad = np.flatnonzero((tension < lo) | (tension > hi))
    if len(bad):
        i = int(bad[0])
        return EstimateStatus.BAD_INPUT, (
            f"tension of C{i + 1} = {tension[i]:.4g} N: outside [{lo:g}, {hi:g}] N"
        )
    return (
        np.asarray(frame.tension, dtype=float),
        np.full(4, np.nan)
        if frame.capstan_travel is None
        else np.asarray(frame.capstan_travel, float),
        np.asarray(frame.wrench, dtype=float),
    )


_LO, _HI = TENSION_RANGE


def _fast_inputs(frame: Frame, max_age: float, wrench_range: np.ndarray):
    """:func:`frame_inputs`' result for a frame that passes every check, found with a few
    array operations (a NaN fails the range tests too); None for any other frame, which the
    checks then name one by one."""
    w, tension, travel = frame.wrench, frame.tension, frame.capstan_travel
    sat = frame.wrench_saturated
    if w is None or tension is None or (sat is not None and np.count_nonzero(np.asarray(sat))):
        return None
    w = np.asarray(w, dtype=float)
    tension = np.asarray(tension, dtype=float)
    if w.shape != (6,) or tension.shape != (8,):
        return None
    # (np.count_nonzero against the size: .all() on a few elements costs several times more)
    in_range = np.count_nonzero(np.abs(w) <= wrench_range) == 6
    if not (in_range and np.count_nonzero((tension >= _LO) & (tension <= _HI)) == 8):
        return None
    if travel is None:
        travel = np.full(4, np.nan)
    else:
        travel = np.asarray(travel, dtype=float)
        if np.count_nonzero(np.isfinite(travel)) < travel.size:
            return None
    t = frame.time
    stamps = frame.stamps
    for stream in (
        ("ft", "gauges", "encoder") if frame.capstan_travel is not None else ("ft", "gauges")
    ):
        stamp = stamps.get(stream, t)
        if stamp is not None and math.isfinite(stamp) and t - stamp > max_age:
            return None
    return tension, travel, w


class FrameBlock:
    """The inputs of the frames observed since the last estimate, summed for their mean.

    ``add(inputs, time)`` takes one frame's :func:`frame_inputs` result: its (tension,
    travel, wrench) are summed (a few array additions, no solve); a flagged frame (NaN,
    missing, stale, saturated or implausible: (EstimateStatus, detail)) is left out of the
    mean and counted in ``dropped``. ``take()`` gives the block's mean inputs, the mean time
    of the frames in it (the block's centre when none was left out) and their count, and
    empties the block; (None, nan, 0) when no frame of it could be used."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Empty the block."""
        self.n = 0  #: frames in the sums
        self.dropped = 0  #: frames left out of them since the last take
        self._sums = None  # [tension (8,), travel (4,), wrench (6,)]
        self._time = 0.0
        self._first = None  # the one frame's inputs while n == 1 (returned as they are)

    @property
    def frames(self) -> int:
        """Frames observed since the last take (in the sums or dropped)."""
        return self.n + self.dropped

    def add(self, inputs, time: float) -> None:
        if isinstance(inputs[0], EstimateStatus):
            self.dropped += 1
            return
        if self.n == 0:
            self._first = inputs
            self._sums = [np.array(x, dtype=float) for x in inputs]
        else:
            for acc, x in zip(self._sums, inputs, strict=True):
                acc += x
        self._time += float(time)
        self.n += 1

    def take(self):
        """((tension, travel, wrench) means, mean time [s], frames) and an empty block; a
        block of one frame gives that frame's inputs as they are."""
        n, sums, first, t = self.n, self._sums, self._first, self._time
        self.clear()
        if n == 0:
            return None, math.nan, 0
        if n == 1:
            return first, t, 1
        return tuple(x / n for x in sums), t / n, n
