"""Anderson acceleration (ccrobot.numerics.anderson_step): its normal equations are summed four
at a time in one pass; this checks that against the plain form, one sum at a time, bit for bit
(the same additions in the same order), over history depths that fill one, two and three
passes, with a restart in between."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.numerics import anderson_step, solve_linear_in_place


def anderson_one_sum_at_a_time(
    xf, gf, F_hist, G_hist, f_prev, g_prev, n_hist, head, m, x_next, A, rhs
):
    """The update with each entry of dF^T dF and dF^T f summed on its own (plain Python)."""
    nv = xf.shape[0]
    if n_hist >= 0:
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
        x_next[:] = gf
        return n_hist, head
    for p in range(n_hist):
        for q in range(p, n_hist):
            s = 0.0
            for k in range(nv):
                s += float(F_hist[p, k]) * float(F_hist[q, k])
            A[p, q] = s
            A[q, p] = s
        s = 0.0
        for k in range(nv):
            s += float(F_hist[p, k]) * float(f_prev[k])
        rhs[p] = s
    trace = sum(float(A[p, p]) for p in range(n_hist))
    reg = 1e-12 * trace + 1e-300
    for p in range(n_hist):
        A[p, p] += reg
    solve_linear_in_place.py_func(A, rhs, n_hist)
    for k in range(nv):
        s = float(gf[k])
        for p in range(n_hist):
            s -= float(G_hist[p, k]) * float(rhs[p])
        x_next[k] = s
    return n_hist, head


@pytest.mark.parametrize("nv, m", [(72, 3), (72, 1), (36, 2), (72, 5), (12, 9)])
def test_interleaved_sums_equal_one_sum_at_a_time_bit_for_bit(nv, m):
    rng = np.random.default_rng(nv + m)
    xs = rng.normal(size=(40, nv))
    gs = xs + 1e-3 * rng.normal(size=(40, nv))
    runs = []
    for fn in (anderson_step, anderson_one_sum_at_a_time):
        F, G = np.zeros((m, nv)), np.zeros((m, nv))
        fp, gp, xn = np.zeros(nv), np.zeros(nv), np.empty(nv)
        A, rhs = np.empty((m, m)), np.empty(m)
        n_hist, head = np.int64(-1), np.int64(0)
        out = []
        for i in range(40):
            if i == 20:  # a restart, as the kernel does when the residual grows
                n_hist, head = np.int64(-1), np.int64(0)
            n_hist, head = fn(xs[i], gs[i], F, G, fp, gp, n_hist, head, m, xn, A, rhs)
            out.append(xn.copy())
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
