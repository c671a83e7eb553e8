"""The level of the axial tension error as the frames without a contact show it.

Along the base axis the step-1 force F/T - W T of a frame without a contact is the F/T's
noise and bias and the sum of the eight cables' tension errors (the cables pull along the
axis), the largest term of the contact force's error. The tension error model
(:class:`~ccrobot.estimation.NoiseModel`, fitted on the gauges' calibration sessions) gives
that sum a variance through the cables' own errors, their bracket correlation and a
common-mode part; on the bench's probe sessions the frames without a contact show the sum
at 0.2-0.8 of the model's standard deviation (the calibration rig loads its brackets
harder and longer than a session does). The step-2 fit weighs the axial force of the
wrench against the moments: an axial variance several times too large leaves the axial
force to the moments' lever, whose errors (the contact point's position, the moments'
tension part) then move it by tens of millinewtons.

:class:`AxialLevel` takes each no-contact frame's axial step-1 force, re-tared
(:class:`~ccrobot.estimation.retare.AxialRetare`: the mean of the no-contact frames before
it taken off), against the re-tared variance (chi^2 of one component), and keeps their mean
over the no-contact frames of the last ``span`` seconds (a mean over a few tenths of a
second follows one stroke's hysteresis, not the level). ``scale`` is ``margin`` times that
mean, clipped to [``lowest``, 1]: the axial variance the step-2 fit takes is the re-tared
one times ``scale``. The margin (3) is there because a press's own load changes the
tension errors' sum after the frames the re-tare measured: on the development sessions the
contact frames' re-tared axial error ran 1.2-2.7 times the free frames' in variance, so a
session whose free frames show a third of the model's variance keeps the model's. The
level only ever narrows the model (a level above it is the calibration's to say, not the
session's), never below ``lowest`` (a 2-fold narrower standard deviation), and is 1 until
``min_frames`` no-contact frames are in. The contact call keeps the tare's variance and
force (the false-contact rate is the model's, as before).
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["AxialLevel"]


class AxialLevel:
    """Running ratio of the no-contact frames' axial step-1 force variance to the model's.

    ``add(time, force_axial, variance)`` takes one frame called no contact at ``time`` [s]:
    its step-1 force along the base axis [N] and the model's variance of it [N^2];
    ``scale`` [-] is ``margin`` times the mean of their ratios over the frames of the last
    ``span`` [s] once ``min_frames`` are in, clipped to [``lowest``, 1] (1 before)."""

    def __init__(
        self, span: float = 5.0, min_frames: int = 32, lowest: float = 0.25, margin: float = 3.0
    ) -> None:
        if not 1.0 <= margin < 1e6:
            raise ValueError(f"AxialLevel.margin = {margin!r}: must be in [1, 1e6)")
        if not 0.0 < lowest <= 1.0:
            raise ValueError(f"AxialLevel.lowest = {lowest!r}: must be in (0, 1]")
        if not 0.0 < span < 1e6:
            raise ValueError(f"AxialLevel.span = {span!r}: must be in (0, 1e6) s")
        if isinstance(min_frames, bool) or not isinstance(min_frames, int) or min_frames < 1:
            raise ValueError(f"AxialLevel.min_frames = {min_frames!r}: must be an integer >= 1")
        self.span, self.min_frames, self.lowest = float(span), min_frames, float(lowest)
        self.margin = float(margin)
        self.reset()

    def reset(self) -> None:
        self._t: deque = deque()
        self._z2: deque = deque()
        self._sum = 0.0
        self.scale = 1.0

    def add(self, time: float, force_axial: float, variance: float) -> None:
        if not (np.isfinite(force_axial) and np.isfinite(variance) and variance > 0.0):
            return
        z2 = float(force_axial) ** 2 / float(variance)
        self._t.append(float(time))
        self._z2.append(z2)
        self._sum += z2
        while self._t[0] < time - self.span:
            self._t.popleft()
            self._sum -= self._z2.popleft()
        if len(self._z2) >= self.min_frames:
            level = self.margin * self._sum / len(self._z2)
            self.scale = float(np.clip(level, self.lowest, 1.0))

    def scaled(self, cov: np.ndarray) -> np.ndarray:
        """``cov`` (6, 6) [base frame, force then moment] with its axial force row and
        column scaled by sqrt(``scale``) (its variance by ``scale``; still positive
        definite); ``cov`` itself when ``scale`` is 1."""
        if self.scale == 1.0:
            return cov
        k = np.ones(6)
        k[2] = np.sqrt(self.scale)
        return cov * np.outer(k, k)
