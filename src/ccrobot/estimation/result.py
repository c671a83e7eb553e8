"""What the contact estimator returns per frame: :class:`ContactEstimate` and its status codes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["ESTIMATE_REASONS", "ContactEstimate", "EstimateStatus"]


class EstimateStatus(IntEnum):
    """Status of one estimate (the ``status`` of the ``estimate`` stream).

    ==  ================  ========================================================================
     0  OK                a contact: force, location (and, where observable, its interval)
     1  NO_CONTACT        the contact force is below the noise threshold: no location reported
     2  UNTARED           the F/T bias tare at the rest state is not done yet
     3  BAD_INPUT         a tension, wrench or encoder sample is missing or not finite, or a
                          tension is outside [-0.5, 1000] N
     4  SATURATED         an F/T axis is out of range (clipped, or beyond ``wrench_range``)
     5  STALE             the F/T or gauge sample is older than ``max_age``
     6  SOLVE_FAILED      the static model did not converge for any candidate location, or
                          the update took more CPU time than ``time_budget``
     7  SEARCHING         a contact whose location is being re-acquired over several updates:
                          the force and the best candidate so far, no interval
    ==  ================  ========================================================================

    ``valid`` is True for OK, NO_CONTACT and SEARCHING.
    """

    OK = 0
    NO_CONTACT = 1
    UNTARED = 2
    BAD_INPUT = 3
    SATURATED = 4
    STALE = 5
    SOLVE_FAILED = 6
    SEARCHING = 7


ESTIMATE_REASONS = {
    EstimateStatus.OK: "",
    EstimateStatus.NO_CONTACT: "",
    EstimateStatus.UNTARED: "F/T tare at the rest state not done yet",
    EstimateStatus.BAD_INPUT: "missing, non-finite or impossible input",
    EstimateStatus.SATURATED: "F/T axis saturated",
    EstimateStatus.STALE: "stale sample",
    EstimateStatus.SOLVE_FAILED: "static model did not converge",
    EstimateStatus.SEARCHING: "",
}

_NAN3 = np.full(3, np.nan)
_NAN44 = np.full((4, 4), np.nan)
_NAN33 = np.full((3, 3), np.nan)


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ContactEstimate:
    """One estimate (SI, robot base frame).

    Attributes
    ----------
    time : float
        Time of the frame it was made from [s].
    force : ndarray, shape (3,)
        Contact force on the robot [N]: zero when no contact is called, NaN when not valid.
    force_std : ndarray, shape (3,)
        Standard deviation of each force component [N]; without a contact, that of the
        step-1 force: a contact of about ``sqrt(contact_chi2)`` of these along an axis would
        have been called one (how small a contact can hide).
    s : float
        Contact arc length from the base plane [m] (NaN: no contact or not located).
    s_low, s_high : float
        95 % interval of ``s`` [m] (NaN: none).
    theta : float
        Material angle of the contact from the C1 side [rad] (NaN: not observable).
    contact : bool
        A contact force above the noise threshold.
    observable : bool
        The location is pinned down: its 95 % interval is narrower than the estimator's
        ``observable_width``.
    T_base_tip : ndarray, shape (4, 4)
        Tip pose with the estimated contact [m] (NaN when no shape was solved).
    status : int
        :class:`EstimateStatus` code.
    valid : bool
        status OK, NO_CONTACT or SEARCHING.
    reason : str
        Why not valid ("" when valid; for SEARCHING how far the search is, e.g.
        "searching: 8 of 24 candidates").
    residual_force : ndarray, shape (3,)
        The step-1 force F/T - W T [N, base frame] the contact decision is made on (NaN
        when not valid): the measured force with the tension errors in it, kept beside the
        estimate for diagnostics.
    force_cov : ndarray, shape (3, 3)
        Covariance of ``force`` [N^2] (its diagonal is ``force_std`` squared; NaN when not
        valid): the 95 % force ellipsoid is (F - force)' inv(force_cov) (F - force) <= 7.81.
    """

    time: float
    force: np.ndarray
    force_std: np.ndarray
    s: float = math.nan
    s_low: float = math.nan
    s_high: float = math.nan
    theta: float = math.nan
    contact: bool = False
    observable: bool = False
    T_base_tip: np.ndarray = field(default_factory=lambda: _NAN44)
    status: int = int(EstimateStatus.BAD_INPUT)
    valid: bool = False
    reason: str = ""
    residual_force: np.ndarray = field(default_factory=lambda: _NAN3)
    force_cov: np.ndarray = field(default_factory=lambda: _NAN33)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force_cov", _frozen(self.force_cov))
        object.__setattr__(self, "residual_force", _frozen(self.residual_force))
        object.__setattr__(self, "force", _frozen(self.force))
        object.__setattr__(self, "force_std", _frozen(self.force_std))
        object.__setattr__(self, "T_base_tip", _frozen(self.T_base_tip))

    @classmethod
    def flagged(
        cls, time: float, status: EstimateStatus, detail: str = "", T_base_tip=None
    ) -> ContactEstimate:
        """An invalid estimate with ``status`` and its reason."""
        reason = ESTIMATE_REASONS[status] + (f": {detail}" if detail else "")
        return cls(
            time,
            _NAN3,
            _NAN3,
            status=int(status),
            valid=False,
            reason=reason,
            T_base_tip=_NAN44 if T_base_tip is None else T_base_tip,
        )

    def as_row(self) -> dict:
        """The fields of the ``estimate`` stream (``ccrobot.frames.SCHEMA``)."""
        return {
            "force": self.force,
            "force_std": self.force_std,
            "s": self.s,
            "s_low": self.s_low,
            "s_high": self.s_high,
            "theta": self.theta,
            "contact": self.contact,
            "observable": self.observable,
            "T_base_tip": self.T_base_tip,
            "status": self.status,
            "valid": self.valid,
            "residual_force": self.residual_force,
            "force_cov": self.force_cov,
        }
