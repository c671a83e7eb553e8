"""A small box-constrained quadratic programme: the step of the inverse statics.

``minimize 1/2 x^T H x - g^T x  subject to  lo <= x <= hi`` for a symmetric positive definite
H of a few variables (the eight tensions), by a primal active-set method: solve on the free
variables, fix the most violated bound, release a fixed variable whose multiplier has the
wrong sign; at most ``2 n + 4`` passes (each one n x n solve), then the last feasible point.
"""

from __future__ import annotations

import numpy as np


def solve_box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser x (n,) of 1/2 x^T H x - g^T x over lo <= x <= hi (H (n, n) SPD, g, lo,
    hi (n,), lo <= hi).

    Examples
    --------
    >>> import numpy as np
    >>> solve_box_qp(np.eye(2), np.array([2.0, -1.0]), np.zeros(2), np.ones(2))
    array([1., 0.])
    """
    n = g.size
    fixed = np.zeros(n, dtype=bool)
    x = np.clip(np.linalg.solve(H, g), lo, hi)
    fixed = (x <= lo) | (x >= hi)
    for _ in range(2 * n + 4):
        free = ~fixed
        xf = x.copy()
        if free.any():
            rhs = g[free] - H[np.ix_(free, fixed)] @ x[fixed]
            xf[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        viol = free & ((xf < lo) | (xf > hi))
        if viol.any():
            # step from x toward xf as far as the bounds allow, fix the first bound met
            d = xf - x
            with np.errstate(divide="ignore", invalid="ignore"):
                t_lo = np.where(viol & (d < 0), (lo - x) / d, np.inf)
                t_hi = np.where(viol & (d > 0), (hi - x) / d, np.inf)
            t_all = np.minimum(t_lo, t_hi)
            k = int(np.argmin(t_all))
            t = float(np.clip(t_all[k], 0.0, 1.0))
            x = np.clip(x + t * d, lo, hi)
            x[k] = lo[k] if t_lo[k] <= t_hi[k] else hi[k]
            fixed[k] = True
            continue
        x = xf
        grad = H @ x - g  # multipliers of the fixed bounds
        release = fixed & (((x <= lo) & (grad < 0)) | ((x >= hi) & (grad > 0)))
        if not release.any():
            return x
        k = int(np.argmax(np.where(release, np.abs(grad), -1.0)))
        fixed[k] = False
    return x
