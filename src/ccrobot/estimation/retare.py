"""The F/T's lateral force bias re-tared on frames without a contact.

The F/T bias drifts after its tare (the Nano17: a rate of about 0.2 mN/s per axis, so
12 mN a minute after the tare), and the estimator's force noise grows with it
(:meth:`ccrobot.estimation.NoiseModel.wrench_covariance`): late in a session a light contact
hides under the drift. On the base's lateral axes (x, y) the step-1 force of a frame without
a contact is the F/T's bias and noise alone (the cables pull along the base axis), so those
frames measure the drifted bias: :class:`LateralRetare` averages the last ``window`` of them
and the estimator takes that mean off the lateral force, its noise then being the mean's
(white noise / sqrt(n)) plus the drift since the mean's time. The axial axis and the moments
are left to the tare: there the tension errors (slow, changing within a press) sit beside
the F/T's bias and would be taken for it.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["LateralRetare"]


class LateralRetare:
    """Running mean of the lateral step-1 force over the last ``window`` no-contact frames.

    ``add(time, force_xy)`` takes one frame called no contact (base frame, [s], [N]);
    ``bias`` (2,) [N] is the mean once ``min_frames`` are in (zero before), ``time`` [s]
    the frames' mean time (None before), ``n`` the frames in it."""

    def __init__(self, window: int = 32, min_frames: int = 8) -> None:
        self.window, self.min_frames = int(window), int(min_frames)
        self.reset()

    def reset(self) -> None:
        self._t: deque = deque(maxlen=self.window)
        self._f: deque = deque(maxlen=self.window)
        self.bias = np.zeros(2)
        self.time: float | None = None
        self.n = 0

    def add(self, time: float, force_xy) -> None:
        self._t.append(float(time))
        self._f.append(np.asarray(force_xy, dtype=float)[:2].copy())
        if len(self._t) >= self.min_frames:
            self.bias = np.mean(self._f, axis=0)
            self.time = float(np.mean(self._t))
            self.n = len(self._t)

    def lateral_variance(
        self, time: float, white: float, drift_rate: float, tared_at: float
    ) -> tuple[float, float]:
        """(variance of the re-tared lateral force, variance of the tare's) at ``time`` [N^2]
        for the F/T's ``white`` noise per sample [N] and bias drift rate [N/s], the tare
        made at ``tared_at`` [s]."""
        tare = (drift_rate * max(time - tared_at, 0.0)) ** 2
        if self.time is None:
            return tare, tare
        return white**2 / self.n + (drift_rate * max(time - self.time, 0.0)) ** 2, tare
