"""A small box-constrained quadratic programme: the step of the inverse statics.

``minimize 1/2 x^T H x - g^T x  subject to  lo <= x <= hi`` for a symmetric positive definite
H of a few variables (the eight tensions), by the primal active-set method (Nocedal & Wright,
Numerical Optimization, algorithm 16.3): from a feasible point, solve on the free variables,
step to the first bound met and fix it, or release the fixed variable whose multiplier has the
wrong sign. The objective never rises; a variable with lo == hi stays fixed; at most ``4 n +
10`` passes (each one solve on the free variables).

Compiled (numba): the QP runs about three times per inverse-statics iteration, and a numpy
``linalg.solve`` on an 8 x 8 system costs more in call overhead (~10 us) than the elimination
itself (``ccrobot.numerics.dense``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccrobot.numerics.dense import solve_linear_in_place
from ccrobot.numerics.jit import copy_into


@njit(cache=True, error_model="numpy")
def _box_qp(H, g, lo, hi, x):  # pragma: no cover - compiled; tested through solve_box_qp
    """The minimiser into x (n,); see the module docstring. The arrays are copied by
    :func:`~ccrobot.numerics.jit.copy_into`, not by slice assignment: numba compiles the
    slice assignment's shape-mismatch message with it (3.4 s of this function's 5.9 s)."""
    n = g.size
    A = np.empty((n, n))
    b = np.empty(n)
    copy_into(A, H)
    copy_into(b, g)
    solve_linear_in_place(A, b, n)
    feasible = True
    for i in range(n):
        if b[i] < lo[i] or b[i] > hi[i]:
            feasible = False
    if feasible:  # the unconstrained minimiser (the common case of a small step)
        copy_into(x, b)
        return
    pinned = np.empty(n, dtype=np.bool_)
    fixed = np.empty(n, dtype=np.bool_)
    for i in range(n):
        x[i] = min(max(b[i], lo[i]), hi[i])
        pinned[i] = hi[i] - lo[i] <= 0.0
        fixed[i] = pinned[i] or x[i] <= lo[i] or x[i] >= hi[i]
    xf = np.empty(n)
    idx = np.empty(n, dtype=np.int64)
    for _ in range(4 * n + 10):
        m = 0
        for i in range(n):
            if not fixed[i]:
                idx[m] = i
                m += 1
        copy_into(xf, x)
        if m > 0:
            for r in range(m):
                s = g[idx[r]]
                for j in range(n):
                    if fixed[j]:
                        s -= H[idx[r], j] * x[j]
                b[r] = s
                for c in range(m):
                    A[r, c] = H[idx[r], idx[c]]
            solve_linear_in_place(A, b, m)
            for r in range(m):
                xf[idx[r]] = b[r]
        # the first bound met on the way from x to xf
        k = -1
        t_min = np.inf
        at_lo = False
        for r in range(m):
            i = idx[r]
            d = xf[i] - x[i]
            if xf[i] < lo[i]:
                t = (lo[i] - x[i]) / d
                if t < t_min:
                    t_min, k, at_lo = t, i, True
            elif xf[i] > hi[i]:
                t = (hi[i] - x[i]) / d
                if t < t_min:
                    t_min, k, at_lo = t, i, False
        if k >= 0:
            t = min(max(t_min, 0.0), 1.0)
            for i in range(n):
                x[i] = min(max(x[i] + t * (xf[i] - x[i]), lo[i]), hi[i])
            x[k] = lo[k] if at_lo else hi[k]
            fixed[k] = True
            continue
        copy_into(x, xf)
        # the multipliers of the fixed bounds: release the worst wrong-signed one
        worst = -1
        worst_size = -1.0
        for i in range(n):
            if fixed[i] and not pinned[i]:
                grad = -g[i]
                for j in range(n):
                    grad += H[i, j] * x[j]
                wrong = (x[i] <= lo[i] and grad < 0.0) or (x[i] >= hi[i] and grad > 0.0)
                if wrong and abs(grad) > worst_size:
                    worst, worst_size = i, abs(grad)
        if worst < 0:
            return
        fixed[worst] = False


def solve_box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser x (n,) of 1/2 x^T H x - g^T x over lo <= x <= hi (H (n, n) SPD, g, lo,
    hi (n,), lo <= hi).

    Examples
    --------
    >>> import numpy as np
    >>> solve_box_qp(np.eye(2), np.array([2.0, -1.0]), np.zeros(2), np.ones(2))
    array([1., 0.])
    """
    x = np.empty(g.size)
    _box_qp(
        np.ascontiguousarray(H, dtype=float),
        np.ascontiguousarray(g, dtype=float),
        np.ascontiguousarray(lo, dtype=float),
        np.ascontiguousarray(hi, dtype=float),
        x,
    )
    return x
