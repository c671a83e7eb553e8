"""The paper's two-step method (``ContactEstimator(method="paper")``): F_c from step 1, s_c
minimising the range-normalised moment and cable-length cost (docs/perception.md section 2)."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation.locate import paper_scores, parabola
from ccrobot.estimation.result import ContactEstimate, EstimateStatus

__all__ = ["paper_estimate"]


def paper_estimate(est, time, T, w, length, F0, cov) -> ContactEstimate:
    """The paper's method for one frame of ``est`` (a ContactEstimator: its solver, grid,
    ranges and warm start): F_c = ``F0`` from step 1, s_c from its cost on the grid, then a
    fixed point (three candidates around the current s_c, parabolic step) to ``paper_tol``.
    ``w`` (6,) the tared F/T wrench (base frame), ``length`` (8,) the measured cable length
    changes (NaN: left out), ``cov`` (6, 6) the contact wrench covariance (its force part
    gives ``force_std``)."""
    s = est.grid_s
    res = est._solve(T, s, F0, 0.0)
    sc = paper_scores(res, w[3:], length, F0, est.torque_range, est.length_range, est.model, s)
    if not np.any(sc.converged):
        return ContactEstimate.flagged(time, EstimateStatus.SOLVE_FAILED, "every candidate")
    i = int(np.argmin(sc.cost))
    x, h = float(s[i]), float(s[1] - s[0]) / 2
    best = (res, i)
    L = est.model.length
    for _ in range(6):
        c = min(max(x, h), L - h)
        ss = np.array([c - h, c, c + h])
        r3 = est._solve(T, ss, F0, 0.0)
        s3 = paper_scores(r3, w[3:], length, F0, est.torque_range, est.length_range, est.model, ss)
        x0, _ = parabola(ss, s3.cost)
        j = int(np.argmin(s3.cost))
        new = x0 if math.isfinite(x0) and abs(x0 - c) <= h else float(ss[j])
        best = (r3, j)
        step = abs(new - x)
        x = min(max(new, 0.0), L)
        h /= 2
        if step < est.paper_tol:
            break
    r, j = best
    est._keep(r, j)
    std = np.sqrt(np.diag(cov)[:3])
    return ContactEstimate(
        time,
        F0,
        std,
        s=x,
        contact=True,
        observable=True,
        T_base_tip=est._tip(r, j),
        status=int(EstimateStatus.OK),
        valid=True,
        residual_force=F0,
        force_cov=cov[:3, :3],
    )
