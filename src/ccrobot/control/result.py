"""Status codes and the result of the inverse statics (:func:`ccrobot.control.inverse`)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ccrobot.statics.result import StaticsResult


class InverseStatus(IntEnum):
    """Exit status of one target of :func:`ccrobot.control.inverse`.

    Examples
    --------
    >>> InverseStatus(1).name
    'UNREACHABLE'
    """

    #: The tip is within ``tol_mm`` (and ``tol_deg``) of the target.
    OK = 0
    #: No tensions within the pretension floor and the cable limits reach the target: the
    #: nearest reachable pose found (a stationary point of the error) is returned.
    UNREACHABLE = 1
    #: The strain limit stops the tip short of the target: the nearest pose found with every
    #: beam within the limit is returned.
    STRAIN_LIMIT = 2
    #: The iteration budget ``max_iter`` ran out while the error was still falling.
    NOT_CONVERGED = 3
    #: The forward model found no equilibrium at the starting tensions (nor from straight):
    #: the returned tensions are the start, the result says why (its ``status``).
    SOLVE_FAILED = 4


INVERSE_REASONS = {
    InverseStatus.OK: "the tip is within the tolerance of the target",
    InverseStatus.UNREACHABLE: "the target lies outside the workspace of the tension limits: "
    "the nearest reachable pose is returned",
    InverseStatus.STRAIN_LIMIT: "the strain limit stops the tip short of the target: the "
    "nearest pose within the limit is returned",
    InverseStatus.NOT_CONVERGED: "the iteration budget (max_iter) ran out before the "
    "tolerance, with the error still falling",
    InverseStatus.SOLVE_FAILED: "the forward model found no equilibrium at the start (see "
    "result.status)",
}


@dataclass(frozen=True, eq=False)
class InverseResult:
    """Result of :func:`ccrobot.control.inverse`; arrays have the targets' batch shape ``...``.

    Attributes
    ----------
    tensions : (..., 8)
        Proximal tensions C1..C8 [N] within [pretension, limits] (and the strain limit).
    tip_position : (..., 3)
        The tip position they give (the forward model, with the friction memory), base
        frame [m].
    error_mm : (...,)
        |target - tip_position| over the targeted ``axes`` [mm].
    rotation_error_deg : (...,)
        Angle of R_target R_tip^T [deg] (0 when no rotation target was given).
    status : (...,) int
        :class:`InverseStatus` per target.
    reason : str or (...,) object array of str
        Why, per target (a str for a single target).
    result : StaticsResult
        The forward solution at ``tensions`` (its ``state``, ``span_tensions`` and
        ``peak_strain``; pass it as ``previous=`` to the next command step).
    iterations : (...,) int
        Gauss-Newton iterations (accepted or rejected steps).
    solves : (...,) int
        Forward load cases solved for the target (Jacobian columns included).
    jacobian : (..., m, 8)
        The iteration's last Jacobian estimate of the tip pose near ``tensions`` (a Broyden
        update of the last forward-difference one): rows position [m/N] (m = 3), then the
        spatial rotation [rad/N] (m = 6) with a rotation target. Pass it as ``jacobian=``
        to the next command step.
    """

    tensions: np.ndarray
    tip_position: np.ndarray
    error_mm: np.ndarray
    rotation_error_deg: np.ndarray
    status: np.ndarray
    reason: object
    result: StaticsResult
    iterations: np.ndarray
    solves: np.ndarray
    jacobian: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """(...,) bool: status OK."""
        return self.status == InverseStatus.OK
