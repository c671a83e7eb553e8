"""The force-only path (docs/perception.md, "Update rate"): the contact force at the full F/T
rate, between the estimator's full updates.

A full update of the weighted method ends in a generalised least-squares force
F = G w_c at the located candidate (G (3, 6) the GLS gain: the candidate's backbone point,
the sensor and model covariance, the normal-contact or known-direction prior). Between full
updates, :meth:`ForceOnly.force_only` takes a new F/T and tension sample, forms the step-1
contact wrench w_c = Ad (w - bias) - W T (W: the cables' unit wrenches at their base
entries, fixed in the base; Ad: the sensor frame to the base frame) and applies the last G:
a few 6-vector products, no solve. The contact decision is step 1's (with the full update's
hysteresis and lateral re-tare), against the last full update's force covariance. Without a located contact (the last full update found none, or
the paper's method) the force is the step-1 force F_c = F_s - sum_a T_a d_a when it is
above the threshold, zero below it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ccrobot.estimation.result import EstimateStatus
from ccrobot.frames import Frame

__all__ = ["ForceEstimate", "ForceOnly"]

_NAN3 = np.full(3, np.nan)
_OK, _NONE = int(EstimateStatus.OK), int(EstimateStatus.NO_CONTACT)


class ForceEstimate(NamedTuple):
    """A force-only estimate: ``time`` [s]; ``force`` (3,) [N, base frame] (zero without a
    contact, NaN when not valid); ``contact``; ``status`` (an
    :class:`~ccrobot.estimation.EstimateStatus` code: OK, NO_CONTACT, UNTARED, BAD_INPUT or
    SATURATED); ``valid``."""

    time: float
    force: np.ndarray
    contact: bool
    status: int
    valid: bool


def _flagged(time: float, status: EstimateStatus) -> ForceEstimate:
    return ForceEstimate(time, _NAN3, False, int(status), False)


class ForceOnly:
    """:meth:`force_only` (a mixin of :class:`~ccrobot.estimation.ContactEstimator`: it
    reads the estimator's tare, cable wrench matrix and last full update)."""

    def force_only(self, frame: Frame) -> ForceEstimate:
        """The contact force of ``frame`` from its wrench and tensions alone, at the last
        full update's location and shape (see the module notes). Never raises: a missing,
        non-finite or saturated sample, or an estimator not yet tared, gives a flagged
        estimate. Reads no encoder and no timestamps (a sample's age is the caller's)."""
        t = frame.time
        if not self.tared:
            return _flagged(t, EstimateStatus.UNTARED)
        if frame.tension is None or frame.wrench is None:
            return _flagged(t, EstimateStatus.BAD_INPUT)
        T = np.asarray(frame.tension, dtype=float)
        w = np.asarray(frame.wrench, dtype=float)
        if T.shape != (8,) or w.shape != (6,):
            return _flagged(t, EstimateStatus.BAD_INPUT)
        if not (np.isfinite(T).all() and np.isfinite(w).all()):
            return _flagged(t, EstimateStatus.BAD_INPUT)
        sat = frame.wrench_saturated
        if (sat is not None and np.any(sat)) or (np.abs(w) > self.wrench_range).any():
            return _flagged(t, EstimateStatus.SATURATED)
        wc = self._Ad @ (w - self.bias) - self.W @ T  # the readings as they are (step 1)
        if self.method == "weighted" and self.retare.time is not None:
            wc[:2] -= self.retare.bias  # the lateral bias re-tared on no-contact frames
        F0 = wc[:3]
        P = self._force_precision
        if P is None or float(F0 @ P @ F0) < self._contact_level():
            return ForceEstimate(t, np.zeros(3), False, _NONE, True)
        return ForceEstimate(t, F0 if self._gain is None else self._gain @ wc, True, _OK, True)
