"""The result of a static solve (every model returns a :class:`StaticsResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ccrobot.robot.description import DEFAULT_STRAIN_LIMIT
from ccrobot.statics.status import STATUS_NAMES, STATUS_REASONS, Status


@dataclass(frozen=True, eq=False)
class StaticsResult:
    """Result of a static solve; every array has the batch shape ``...`` in front.

    Attributes
    ----------
    state : (..., N, 3)
        Per beam tip (r, z, theta) in its bending frame [m, m, rad] (warm-start input).
    T_base_beam_base, T_base_beam_tip : (..., N, 4, 4)
        Pose of each beam's base face and tip face (ring frames) in the base frame [m].
    tip_pose : (..., 4, 4)
        Pose of the tip frame (distal face of the tip cap) in the base frame [m].
    cable_points : (..., 8, J, 3)
        Cable path nodes in the base frame [m], NaN past each cable's last node.
    span_tensions : (..., 8, J - 1)
        Tension in each cable span [N], NaN past the last span. The frames, ``cable_points``
        and ``span_tensions`` are None when solved with ``full_output=False``.
    cable_lengths, cable_length_change : (..., 8)
        Cable path length from the base entry to the anchor, and its change from the
        straight robot (negative: shorter) [m].
    base_wrench : (..., 6)
        Wrench [Fx, Fy, Fz, Mx, My, Mz] the robot exerts on its base (cut just distal of the
        cable entries), in the F/T sensor frame about its origin [N, N m].
    sensed_wrench : (..., 6) or None
        What the F/T sensor reads, [Fx, Fy, Fz, Mx, My, Mz] in its frame about its origin
        [N, N m] (docs/model.md section 7): with the sensor carrying the robot and the cable
        entry guides, the contact wrench plus every cable's drive tension along its entry
        direction d_a (``ccrobot.statics.cable_entry_directions``), so that F_s - sum_a T_a
        d_a = F_c (the paper's contact-force equation) holds.
    ring_gap : (..., N) or None
        Smallest axial gap between the rims of the two rings at each beam [m] (0 where the
        notch is closed).
    rim_force : (..., N) or None
        Force the rims of each beam's notch carry [N] (0 where the notch is open).
    peak_strain : (..., N)
        Peak surface bending strain of each beam [-].
    strain_limit_exceeded : (...,) bool
        Property: the largest ``peak_strain`` over the beams exceeds ``strain_limit``.
    beam_loads : (..., N, 3)
        Cut-section loads at each beam tip in its bending frame: F_r, F_z [N], M [N m].
    status : (...,) int
        :class:`~ccrobot.statics.Status` value of each load case: 0 converged,
        1 max_iterations, 2 non_finite, 3 diverged, 4 beam_angle_limit, 5 buckled,
        6 no_equilibrium_on_load_path, 7 shooting_failed (the table in
        :mod:`ccrobot.statics.status`). Every output of a non-converged case is that of its
        last iterate: check ``converged`` before using it.
    iterations : (...,) int
        Fixed-point map evaluations (rod: Newton steps).
    residual : (...,) float
        max |g(x) - x| at the returned state under the full load (theta in rad, r and z over
        the beam length; rod: its convergence measure).
    load_fraction : (...,) float
        The fraction lambda of the load that the reported state solves: 1.0 when the full
        load was applied, < 1 exactly when ``status`` is NO_EQUILIBRIUM_ON_LOAD_PATH (the
        last load level load continuation converged at).
    strain_limit : float
        The recoverable strain the flag ``strain_limit_exceeded`` compares with [-]: the
        robot's ``material.strain_limit`` (the Solver fills it in; 0.08 when not given).
    """

    state: np.ndarray
    T_base_beam_base: np.ndarray | None
    T_base_beam_tip: np.ndarray | None
    tip_pose: np.ndarray
    cable_points: np.ndarray | None
    span_tensions: np.ndarray | None
    cable_lengths: np.ndarray
    cable_length_change: np.ndarray
    base_wrench: np.ndarray
    peak_strain: np.ndarray
    beam_loads: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    load_fraction: np.ndarray
    sensed_wrench: np.ndarray | None = None
    ring_gap: np.ndarray | None = None
    rim_force: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    strain_limit: float = DEFAULT_STRAIN_LIMIT

    @property
    def converged(self) -> np.ndarray:
        """Boolean array (...,): status == converged."""
        return self.status == Status.CONVERGED

    @property
    def min_ring_gap(self) -> np.ndarray:
        """(...,) smallest rim gap over all notches [m]; >= 0 (to solver tolerance): the
        rims never pass through each other."""
        return self.ring_gap.min(axis=-1)

    @property
    def closed_notches(self) -> np.ndarray:
        """(..., N) bool: the notches whose rims touch and carry a force."""
        return self.rim_force > 0.0

    @property
    def strain_limit_exceeded(self) -> np.ndarray:
        """Boolean array (...,): the peak surface strain of some beam exceeds
        ``strain_limit`` (the material would not fully recover: model.md section 5). Computed
        from ``peak_strain``; it does not change the solution."""
        return np.max(self.peak_strain, axis=-1) > self.strain_limit

    @property
    def tip_position(self) -> np.ndarray:
        """(..., 3) tip position in the base frame [m]."""
        return self.tip_pose[..., :3, 3]

    @property
    def status_names(self) -> np.ndarray:
        """Status codes as names (``STATUS_NAMES``), object array of shape (...,)."""
        return np.vectorize(STATUS_NAMES.get, otypes=[object])(self.status)

    def raise_for_status(self) -> StaticsResult:
        """Raise ``RuntimeError`` naming the count, the reasons and the first failed index if
        any element did not converge; return self otherwise."""
        bad = ~self.converged
        if np.any(bad):
            flat_bad = np.atleast_1d(bad)
            idx = np.argwhere(flat_bad)
            codes = np.atleast_1d(self.status)[flat_bad]
            reasons = "; ".join(f"{STATUS_NAMES[c]}: {STATUS_REASONS[Status(c)]}"
                                for c in sorted({int(c) for c in codes}))
            first = tuple(int(i) for i in idx[0])
            raise RuntimeError(
                f"{int(bad.sum())} of {bad.size} load case(s) did not converge ({reasons});"
                f" first at index {first}"
                f" (status {STATUS_NAMES[int(np.atleast_1d(self.status)[first])]},"
                f" load_fraction {float(np.atleast_1d(self.load_fraction)[first]):.6g})"
            )
        return self
