"""The strain-safe scale of a tension set: the largest factor on the tensions at which every
beam stays within the robot's recoverable strain (docs/model.md section 5, "The strain-safe
envelope").

One cable at a time, the presets' documented ranges stay within ``strain_limit``; two cables
of different segments, or all eight at once, can exceed it well inside each cable's own range.
:func:`strain_safe_scale` answers, per load case, by how much a tension set must be scaled down
(or may be scaled up, with ``max_scale`` > 1) to stay within the limit.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

from ccrobot.statics.loads import check_flag, validate_tensions
from ccrobot.statics.solver import Solver
from ccrobot.statics.status import STATUS_NAMES

__all__ = ["ScaleStatus", "StrainSafeScale", "strain_safe_scale"]


class ScaleStatus(enum.IntEnum):
    """Exit status of one load case of :func:`strain_safe_scale`."""

    #: The limit lies in [scale, scale + xtol]: ``scale`` is within it, ``upper`` beyond.
    LIMIT_REACHED = 0
    #: Every beam is within the limit up to ``max_scale``: ``scale`` = ``max_scale``.
    WITHIN_LIMIT = 1
    #: A solve on the way did not converge (``solve_status`` says why) before the limit was
    #: bracketed: ``scale`` is the largest factor verified within the limit, ``upper`` the
    #: factor whose solve failed.
    SOLVE_FAILED = 2


SCALE_REASONS = {
    ScaleStatus.LIMIT_REACHED: "the peak strain reaches the strain limit between scale and upper",
    ScaleStatus.WITHIN_LIMIT: "every beam stays within the strain limit up to max_scale",
    ScaleStatus.SOLVE_FAILED: "a solve did not converge before the limit was bracketed",
}


@dataclasses.dataclass(frozen=True)
class StrainSafeScale:
    """Result of :func:`strain_safe_scale`; every array has the tensions' batch shape (...).

    Attributes
    ----------
    scale : (...,) float
        The largest factor s (to ``xtol``) with every beam's peak strain <= ``strain_limit``
        at s * tensions, 0 <= s <= ``max_scale`` [-].
    upper : (...,) float
        The smallest factor found beyond the limit (or whose solve failed); NaN for
        WITHIN_LIMIT [-].
    peak_strain : (...,) float
        The largest beam peak strain at ``scale`` * tensions [-] (0 at scale 0).
    status : (...,) int
        :class:`ScaleStatus` per case.
    solve_status : (...,) int
        The :class:`~ccrobot.statics.Status` of the failed solve for SOLVE_FAILED, else
        CONVERGED (0).
    solves : (...,) int
        Solves spent on the case.
    strain_limit : float
        The limit used: the solver's robot's ``material.strain_limit`` [-].
    """

    scale: np.ndarray
    upper: np.ndarray
    peak_strain: np.ndarray
    status: np.ndarray
    solve_status: np.ndarray
    solves: np.ndarray
    strain_limit: float

    @property
    def reasons(self) -> np.ndarray:
        """(...,) str: why each case ended as it did (the failed solve's status named)."""
        out = np.empty(self.status.shape, dtype=object)
        for idx in np.ndindex(self.status.shape):
            code = ScaleStatus(int(self.status[idx]))
            text = SCALE_REASONS[code]
            if code == ScaleStatus.SOLVE_FAILED:
                text += f" ({STATUS_NAMES[int(self.solve_status[idx])]})"
            out[idx] = text
        return out


def _check_number(name: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name} = {value!r}: must be a finite number in ({low:g}, {high:g}]")
    v = float(value)
    if not (low < v <= high and math.isfinite(v)):
        raise ValueError(f"{name} = {value!r}: must be finite, in ({low:g}, {high:g}]")
    return v


def strain_safe_scale(
    solver: Solver,
    tensions: Any,
    *,
    unloading: Any = False,
    max_scale: float = 1.0,
    xtol: float = 1e-6,
    grid: int = 8,
) -> StrainSafeScale:
    """The largest factor on each tension set that keeps every beam within the strain limit.

    For each load case, the largest s in [0, ``max_scale``] such that the solve of
    s * ``tensions`` (no other load) converges with every beam's ``peak_strain`` <= the
    solver's robot's ``material.strain_limit``. The peak strain is scanned on ``grid``
    equally spaced factors (max_scale k / grid, k = 1..grid, one batched solve) and the first
    factor past the limit is bracketed with the last one within it; the bracket is then
    bisected (each step one batched solve of the cases still open) until it is narrower than
    ``xtol``. Each solve is the solver's own (cold start, load continuation), so
    ``solver.solve(scale * tensions)`` gives the reported ``peak_strain``. A peak strain that
    crosses the limit and comes back within one grid step is not resolved (it rises
    monotonically with the scale in every case measured, docs/model.md section 5).

    Parameters
    ----------
    solver : Solver
        The forward model (its robot's ``strain_limit`` is the limit).
    tensions : array_like, shape (..., 8), or dict
        Tension sets C1..C8 [N], >= 0.
    unloading : bool or array_like of bool, shape (...)
        The friction law of every solve (as :meth:`Solver.solve`).
    max_scale : float
        The largest factor considered (default 1: how far a set must be scaled down), > 0.
    xtol : float
        Width of the final bracket [-] (0 < xtol <= max_scale / grid).
    grid : int
        Factors of the first scan, 1 to 64.

    Returns
    -------
    StrainSafeScale
        Per case ``scale``, ``upper``, ``peak_strain``, ``status`` (:class:`ScaleStatus`),
        ``solve_status``, ``solves``; never raises for a case, ``reasons`` says why each ended.

    Examples
    --------
    >>> import ccrobot
    >>> from ccrobot.statics import strain_safe_scale
    >>> solver = ccrobot.Solver(ccrobot.load_robot("dual"))
    >>> out = strain_safe_scale(solver, {"C1": 9.5, "C2": 4.3})
    >>> round(float(out.scale), 3), int(out.status)   # scaled down to reach 8 %
    (0.806, 0)
    """
    if not isinstance(solver, Solver):
        raise ValueError(f"solver = {type(solver).__name__}: must be a ccrobot.Solver")
    t = validate_tensions(tensions)
    max_scale = _check_number("max_scale", max_scale, 0.0, math.inf)
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or not 1 <= grid <= 64:
        raise ValueError(f"grid = {grid!r}: must be an integer in [1, 64]")
    xtol = _check_number("xtol", xtol, 0.0, max_scale / grid)
    batch_shape = t.shape[:-1]
    B = math.prod(batch_shape)
    tb = t.reshape(B, t.shape[-1])
    try:
        unl = np.broadcast_to(np.asarray(unloading), batch_shape).reshape(B)
    except ValueError:
        raise ValueError(
            f"unloading has shape {np.shape(unloading)}: must broadcast to {batch_shape}"
        ) from None
    if unl.dtype != bool:
        unl = np.array([check_flag("unloading", u) for u in unl.tolist()], dtype=bool)
    limit = float(solver.robot.material.strain_limit)

    lo = np.zeros(B)
    hi = np.full(B, np.nan)
    peak_lo = np.zeros(B)
    status = np.full(B, int(ScaleStatus.LIMIT_REACHED))
    solve_status = np.zeros(B, dtype=np.int64)
    solves = np.full(B, grid)

    # the scan: every case at every grid factor in one batched solve
    factors = max_scale * np.arange(1, grid + 1) / grid
    scan = solver.solve(
        tb[:, None, :] * factors[None, :, None], unloading=np.broadcast_to(unl[:, None], (B, grid))
    )
    peak = scan.peak_strain.max(axis=-1)
    bad = ~scan.converged | (peak > limit)
    first = np.argmax(bad, axis=1)
    open_ = bad.any(axis=1)
    rows = np.arange(B)
    status[~open_] = ScaleStatus.WITHIN_LIMIT
    lo[~open_] = max_scale
    peak_lo[~open_] = peak[~open_, grid - 1]
    k = first[open_]
    hi[open_] = factors[k]
    lo[open_] = np.where(k > 0, factors[np.maximum(k - 1, 0)], 0.0)
    peak_lo[open_] = np.where(k > 0, peak[rows[open_], np.maximum(k - 1, 0)], 0.0)
    failed = open_ & ~scan.converged[rows, first]
    status[failed] = ScaleStatus.SOLVE_FAILED
    solve_status[failed] = scan.status[rows[failed], first[failed]]

    # bisection of the open brackets, one batched solve per step
    active = open_ & ~failed
    while np.any(active & (hi - lo > xtol)):
        idx = np.flatnonzero(active & (hi - lo > xtol))
        mid = 0.5 * (lo[idx] + hi[idx])
        res = solver.solve(tb[idx] * mid[:, None], unloading=unl[idx])
        solves[idx] += 1
        p = res.peak_strain.max(axis=-1)
        ok = res.converged
        within = ok & (p <= limit)
        lo[idx[within]] = mid[within]
        peak_lo[idx[within]] = p[within]
        hi[idx[~within]] = mid[~within]
        fail = idx[~ok]
        status[fail] = ScaleStatus.SOLVE_FAILED
        solve_status[fail] = res.status[~ok]
        active[fail] = False

    def shaped(a):
        return a.reshape(batch_shape)

    return StrainSafeScale(
        scale=shaped(lo),
        upper=shaped(hi),
        peak_strain=shaped(peak_lo),
        status=shaped(status),
        solve_status=shaped(solve_status),
        solves=shaped(solves),
        strain_limit=limit,
    )
