"""The wrench of point forces, and the same wrench expressed at another frame (compiled).

A wrench here is [F; M] with M about the origin of the frame its components are written in.
The base wrench of every model (core kernel, rod) is summed with :func:`add_point_force` in
the base frame and moved to the F/T sensor frame with :func:`wrench_at_frame`.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def add_point_force(W, q0, q1, q2, f0, f1, f2):
    """W += the wrench of force f [N] applied at point q [m] (about the origin of q's frame)."""
    W[0] += f0
    W[1] += f1
    W[2] += f2
    W[3] += q1 * f2 - q2 * f1
    W[4] += q2 * f0 - q0 * f2
    W[5] += q0 * f1 - q1 * f0


@njit(cache=True, error_model="numpy")
def wrench_at_frame(W, T_base_frame, out):
    """out = wrench W (6,) [N, N m], given in the base frame about its origin, expressed in the
    frame with pose ``T_base_frame`` (4, 4) and about that frame's origin:
    F_s = R^T F, M_s = R^T (M - p x F).

    Examples
    --------
    >>> import numpy as np
    >>> T = np.eye(4); T[2, 3] = 0.1          # a frame 0.1 m above the base origin
    >>> out = np.empty(6)
    >>> wrench_at_frame(np.array([1.0, 0, 0, 0, 0, 0]), T, out)
    >>> out.round(12).tolist()                # 1 N along x below the frame: -0.1 N m about y
    [1.0, 0.0, 0.0, 0.0, -0.1, 0.0]
    """
    p0 = T_base_frame[0, 3]
    p1 = T_base_frame[1, 3]
    p2 = T_base_frame[2, 3]
    m0 = W[3] - (p1 * W[2] - p2 * W[1])
    m1 = W[4] - (p2 * W[0] - p0 * W[2])
    m2 = W[5] - (p0 * W[1] - p1 * W[0])
    for c in range(3):
        out[c] = (T_base_frame[0, c] * W[0] + T_base_frame[1, c] * W[1]
                  + T_base_frame[2, c] * W[2])
        out[3 + c] = (T_base_frame[0, c] * m0 + T_base_frame[1, c] * m1
                      + T_base_frame[2, c] * m2)
