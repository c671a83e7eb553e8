"""A small box-constrained quadratic programme: the step of the inverse statics.

``minimize 1/2 x^T H x - g^T x  subject to  lo <= x <= hi`` for a symmetric positive definite
H of a few variables (the eight tensions), by the primal active-set method (Nocedal & Wright,
Numerical Optimization, algorithm 16.3): from a feasible point, solve on the free variables,
step to the first bound met and fix it, or release the fixed variable whose multiplier has the
wrong sign. The objective never rises; a variable with lo == hi stays fixed; at most ``4 n +
10`` passes (each one solve on the free variables).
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
    x = np.linalg.solve(H, g)
    if np.all(x >= lo) and np.all(x <= hi):
        return x  # the unconstrained minimiser is feasible (the common case of a small step)
    x = np.clip(x, lo, hi)
    pinned = hi - lo <= 0.0
    fixed = pinned | (x <= lo) | (x >= hi)
    for _ in range(4 * g.size + 10):
        free = ~fixed
        xf = x.copy()
        if free.any():
            Hf = H[free][:, free]
            xf[free] = np.linalg.solve(Hf, g[free] - H[free][:, fixed] @ x[fixed])
        d = xf - x
        block_lo = free & (xf < lo)
        block_hi = free & (xf > hi)
        if block_lo.any() or block_hi.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(block_lo, (lo - x) / d, np.where(block_hi, (hi - x) / d, np.inf))
            k = int(np.argmin(t))
            x = np.clip(x + max(0.0, min(1.0, float(t[k]))) * d, lo, hi)
            x[k] = lo[k] if block_lo[k] else hi[k]
            fixed[k] = True
            continue
        x = xf
        grad = H @ x - g  # = the multipliers of the fixed bounds (sign by side)
        wrong = fixed & ~pinned & (((x <= lo) & (grad < 0)) | ((x >= hi) & (grad > 0)))
        if not wrong.any():
            return x
        k = int(np.argmax(np.where(wrong, np.abs(grad), -1.0)))
        fixed[k] = False
    return x
