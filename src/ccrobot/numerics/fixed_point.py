"""Anderson acceleration (type II) of a fixed-point iteration x -> g(x), compiled.

Anderson mixing removes the period-2 oscillation of the plain iteration of the static model at
large deflection (model.md section 4); the core kernel, the rod's outer iteration and (through
``numpy.linalg.lstsq``) the loop reference use the same update.
"""

from __future__ import annotations

from numba import njit

from ccrobot.numerics.dense import solve_linear_in_place


@njit(cache=True, error_model="numpy")
def anderson_step(xf, gf, F_hist, G_hist, f_prev, g_prev, n_hist, head, m, x_next, A, rhs):
    """Anderson (type II) update from the current x, g(x) (flattened, scaled).

    Keeps the last ``m`` differences of f = g - x and of g in ring buffers; solves the small
    least-squares problem min ||f - dF gamma|| by regularised normal equations and writes
    x_next = g - dG gamma. ``A`` (m, m) and ``rhs`` (m,) are scratch space; ``n_hist`` = -1
    starts a fresh history. Returns the new (n_hist, head).
    """
    nv = xf.shape[0]
    if n_hist >= 0:  # not the first call: push the newest differences
        for k in range(nv):
            F_hist[head, k] = (gf[k] - xf[k]) - f_prev[k]
            G_hist[head, k] = gf[k] - g_prev[k]
        head = (head + 1) % m
        n_hist = min(n_hist + 1, m)
    else:
        n_hist = 0
    for k in range(nv):
        f_prev[k] = gf[k] - xf[k]
        g_prev[k] = gf[k]
    if n_hist == 0:
        for k in range(nv):
            x_next[k] = gf[k]
        return n_hist, head
    for p in range(n_hist):
        # row p of dF^T dF and of dF^T f: four sums per pass over k (the same order of
        # additions as one sum at a time, so the same bits; four independent chains of
        # additions instead of one: 13 % less time for this function at m = 3, nv = 72)
        for q0 in range(p, n_hist + 1, 4):
            r0 = F_hist[q0] if q0 < n_hist else f_prev
            r1 = F_hist[q0 + 1] if q0 + 1 < n_hist else f_prev
            r2 = F_hist[q0 + 2] if q0 + 2 < n_hist else f_prev
            r3 = F_hist[q0 + 3] if q0 + 3 < n_hist else f_prev
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for k in range(nv):
                fp = F_hist[p, k]
                s0 += fp * r0[k]
                s1 += fp * r1[k]
                s2 += fp * r2[k]
                s3 += fp * r3[k]
            for q, s in ((q0, s0), (q0 + 1, s1), (q0 + 2, s2), (q0 + 3, s3)):
                if q < n_hist:
                    A[p, q] = s
                    A[q, p] = s
                elif q == n_hist:
                    rhs[p] = s
    trace = 0.0
    for p in range(n_hist):
        trace += A[p, p]
    reg = 1e-12 * trace + 1e-300
    for p in range(n_hist):
        A[p, p] += reg
    solve_linear_in_place(A, rhs, n_hist)  # rhs becomes gamma
    for k in range(nv):
        s = gf[k]
        for p in range(n_hist):
            s -= G_hist[p, k] * rhs[p]
        x_next[k] = s
    return n_hist, head
