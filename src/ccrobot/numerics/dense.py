"""A small dense linear solve (Gaussian elimination with partial pivoting), compiled.

Used for Anderson's normal equations (m x m, m <= 20) and the rod's 6 x 6 Newton steps, where
a LAPACK call through numpy costs more than the elimination itself.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def solve_linear_in_place(A, b, n):
    """Solve A[:n, :n] y = b[:n] by Gaussian elimination with partial pivoting, overwriting A
    and leaving y in b. Returns False, with b undefined, if a pivot is exactly zero.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[2.0, 1.0], [1.0, 3.0]]); b = np.array([3.0, 5.0])
    >>> bool(solve_linear_in_place(A, b, 2)), b.round(12).tolist()
    (True, [0.8, 1.4])
    """
    for p in range(n):
        piv = p
        for q in range(p + 1, n):
            if abs(A[q, p]) > abs(A[piv, p]):
                piv = q
        if A[piv, p] == 0.0:
            return False
        if piv != p:
            for c in range(n):
                A[p, c], A[piv, c] = A[piv, c], A[p, c]
            b[p], b[piv] = b[piv], b[p]
        for q in range(p + 1, n):
            fac = A[q, p] / A[p, p]
            for c in range(p, n):
                A[q, c] -= fac * A[p, c]
            b[q] -= fac * b[p]
    for p in range(n - 1, -1, -1):
        s = b[p]
        for c in range(p + 1, n):
            s -= A[p, c] * b[c]
        b[p] = s / A[p, p]
    return True
