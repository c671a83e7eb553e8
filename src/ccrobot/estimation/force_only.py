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

:meth:`ForceOnly.force_only_state` is that reading of the estimator as a snapshot
(:class:`ForceOnlyState`) and :func:`force_from_state` the path on it: the live loop keeps
the snapshot of the newest full update (made on a worker thread or in a child process) and
runs the path on the frames in between (``ccrobot.runtime.contact_stage``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ccrobot.estimation.result import EstimateStatus
from ccrobot.frames import Frame

__all__ = ["ForceEstimate", "ForceOnly", "ForceOnlyState", "force_from_state"]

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


class ForceOnlyState(NamedTuple):
    """What the force-only path reads of the estimator after its last full update: a
    snapshot (its arrays are never written afterwards; picklable, so that an estimator in
    another process can send it with each result: ``ccrobot.runtime.contact_stage``).

    ``adjoint`` (6, 6): sensor-frame wrench to base frame; ``bias`` (6,) the F/T bias
    [N, N m, sensor frame]; ``cable_wrench`` (6, 8) W, the cables' unit wrenches [-, m];
    ``wrench_range`` (6,) the F/T's range [N, N m]; ``lateral_bias`` (2,) the re-tared
    lateral force bias [N, base frame] (None: none); ``gain`` (3, 6) the GLS gain of the
    located contact (None: no located contact); ``precision`` (3, 3) the inverse step-1
    force covariance [1/N^2] (None: no full update yet); ``level``: the chi^2 above which
    the step-1 force is a contact (the hysteresis state of the last full update);
    ``tared``; ``moment_bias`` (3,) the re-tared moments' bias [N m, base frame] (None:
    none); ``axial_bias`` the re-tared axial force's bias [N, base frame] (None: none)."""

    adjoint: np.ndarray
    bias: np.ndarray
    cable_wrench: np.ndarray
    wrench_range: np.ndarray
    lateral_bias: np.ndarray | None
    gain: np.ndarray | None
    precision: np.ndarray | None
    level: float
    tared: bool
    moment_bias: np.ndarray | None = None
    axial_bias: float | None = None


def force_from_state(state: ForceOnlyState, frame: Frame) -> ForceEstimate:
    """The contact force of ``frame`` from its wrench and tensions alone, with the
    estimator's ``state`` after its last full update (see the module notes). Never raises:
    a missing, non-finite or saturated sample, or an estimator not yet tared, gives a
    flagged estimate. Reads no encoder and no timestamps (a sample's age is the caller's)."""
    t = frame.time
    if not state.tared:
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
    if (sat is not None and np.any(sat)) or (np.abs(w) > state.wrench_range).any():
        return _flagged(t, EstimateStatus.SATURATED)
    wc = state.adjoint @ (w - state.bias) - state.cable_wrench @ T  # the readings as they are
    if state.lateral_bias is not None:
        wc[:2] -= state.lateral_bias  # the lateral bias re-tared on no-contact frames
    if state.moment_bias is not None:
        wc[3:] -= state.moment_bias  # and the moments' bias
    F0 = wc[:3]
    P = state.precision
    if P is None or float(F0 @ P @ F0) < state.level:
        return ForceEstimate(t, np.zeros(3), False, _NONE, True)
    if state.axial_bias is not None:  # the axial force's bias (step 2's, not the call's)
        wc[2] -= state.axial_bias
    return ForceEstimate(t, F0 if state.gain is None else state.gain @ wc, True, _OK, True)


class ForceOnly:
    """:meth:`force_only` (a mixin of :class:`~ccrobot.estimation.ContactEstimator`: it
    reads the estimator's tare, cable wrench matrix and last full update)."""

    def force_only_state(self) -> ForceOnlyState:
        """The snapshot :meth:`force_only` works from (:class:`ForceOnlyState`)."""
        retared = self.method == "weighted" and self.retare.time is not None
        return ForceOnlyState(
            self._Ad,
            self.bias,
            self.W,
            self.wrench_range,
            self.retare.bias if retared else None,
            self._gain,
            self._force_precision,
            float(self._contact_level()),
            bool(self.tared),
            self.moment_retare.bias
            if self.method == "weighted" and self.moment_retare.time is not None
            else None,
            self.axial_retare.bias
            if self.method == "weighted" and self.axial_retare.time is not None
            else None,
        )

    def force_only(self, frame: Frame) -> ForceEstimate:
        """The contact force of ``frame`` from its wrench and tensions alone, at the last
        full update's location and shape (:func:`force_from_state` of
        :meth:`force_only_state`)."""
        return force_from_state(self.force_only_state(), frame)
