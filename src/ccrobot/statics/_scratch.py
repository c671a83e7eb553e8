"""Scratch of the compiled solver (:mod:`ccrobot.statics._kernel`): the ``Work`` arrays of one
map evaluation with the constants of a solve, the ``Accel`` (Anderson) history, their
allocation and reset, and the scaled state vector and residual of the fixed-point iteration.

The helpers are inlined at numba's IR level (``inline="always"``): they are not compiled as
functions of their own. A batch range allocates one set and reuses it from one load case to
the next (:func:`fresh_work` makes it equal to a new one).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ccrobot.beams.tbcm import beam_coefficients
from ccrobot.kinematics import beam_angle_cos_sin

Work = namedtuple("Work", ["R_ring", "p_ring", "R_b", "p_b", "R_B", "P_tip", "P_node", "u_span",
                           "L_span", "T_span", "S_span", "loads", "EI_used", "gx", "q_ext",
                           "c_ext", "dphi", "root_moment", "rim_force", "tip_moment", "kappa",
                           "cs_alpha", "coef", "inv_h", "cs_theta"])
Work.__doc__ = ("Scratch arrays of one map evaluation and the per-beam constants of a solve "
                "(see _work_arrays).")
Accel = namedtuple("Accel", ["xf", "gf", "x_next", "F_hist", "G_hist", "f_prev", "g_prev", "A",
                             "rhs"])
Accel.__doc__ = "Anderson acceleration state and scratch (see _accel_arrays)."


@njit(cache=True, error_model="numpy", inline="always")
def _residual(x, gx, inv_h):
    """max over beams of max(|d theta|, |d r| / h, |d z| / h) (``inv_h`` (N,): 1 / h per
    beam); inf if any is NaN or inf."""
    res = 0.0
    for i in range(x.shape[0]):
        ih = inv_h[i]
        for d in (abs(gx[i, 2] - x[i, 2]), abs(gx[i, 0] - x[i, 0]) * ih,
                  abs(gx[i, 1] - x[i, 1]) * ih):
            if not (d < np.inf):  # NaN compares false: caught here, never lost in a max
                return np.inf
            if d > res:
                res = d
    return res


@njit(cache=True, error_model="numpy", inline="always")
def _pack(x, inv_h, out):
    """Scaled flat vector of a state: (r / h, z / h, theta) per beam (``inv_h``: 1 / h; a
    product, not a division: with the residual's, 144 divisions per iteration, 7 % of the
    time per map)."""
    for i in range(x.shape[0]):
        ih = inv_h[i]
        out[3 * i] = x[i, 0] * ih
        out[3 * i + 1] = x[i, 1] * ih
        out[3 * i + 2] = x[i, 2]


@njit(cache=True, error_model="numpy", inline="always")
def _unpack(v, beam, x):
    for i in range(x.shape[0]):
        h = beam[i, 1]
        x[i, 0] = v[3 * i] * h
        x[i, 1] = v[3 * i + 1] * h
        x[i, 2] = v[3 * i + 2]


@njit(cache=True, error_model="numpy", inline="always")
def _coefficients(coef, i):
    """Row i of the (N, 15) coefficient table as the tuple that
    :func:`ccrobot.beams.tbcm.response_from_coefficients` takes (one signature)."""
    return (coef[i, 0], coef[i, 1], coef[i, 2], coef[i, 3], coef[i, 4], coef[i, 5], coef[i, 6],
            coef[i, 7], coef[i, 8], coef[i, 9], coef[i, 10], coef[i, 11], coef[i, 12],
            coef[i, 13], coef[i, 14])


@njit(cache=True, error_model="numpy", inline="always")
def _work_arrays(n, nc, J, n_ext, beam, variant):
    """Scratch arrays of one iteration map: ring frames, beam frames, tip points, cable nodes,
    span directions, lengths, tensions and accumulated angles, beam loads, EI, g(x), external
    load points and their centreline points, node deflections, root moments, rim forces, the
    material law's curvature per beam (its warm start, 0 = cold), cos and sin of every beam's
    theta (written by the frame chain, reused by the outputs); and the constants of the
    robot and ``variant``, filled here: cos / sin of the beam angles, every beam's 15
    coefficients of :func:`ccrobot.beams.tbcm.beam_coefficients` (they depend on the beam's
    shear number only, not on the state) and 1 / h (the residual's and Anderson's scale)."""
    work = Work(np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3, 3)),
                np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((nc, J, 3)),
                np.empty((nc, J, 3)), np.empty((nc, J)), np.empty((nc, J)), np.empty((nc, J)),
                np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.zeros((n_ext, 3)),
                np.zeros((n_ext, 3)), np.empty(J), np.empty(n), np.empty(n), np.empty(n),
                np.zeros(n), np.empty((n, 2)), np.empty((n, 15)), np.empty(n), np.empty((n, 2)))
    beam_angle_cos_sin(beam, work.cs_alpha)
    for i in range(n):
        work.inv_h[i] = 1.0 / beam[i, 1]
        c = beam_coefficients(beam[i, 5], variant)
        for k in range(15):
            work.coef[i, k] = c[k]
    return work


@njit(cache=True, error_model="numpy", inline="always")
def _fresh_work(work):
    """Make reused scratch ``work`` equal to a new one for the next load case: the material
    law's warm start cold again, the external load points zero (everything else is written
    before it is read)."""
    for i in range(work.kappa.shape[0]):
        work.kappa[i] = 0.0
    for e in range(work.q_ext.shape[0]):
        for c in range(3):
            work.q_ext[e, c] = 0.0
            work.c_ext[e, c] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _accel_arrays(nv, m_aa):
    """Anderson history of depth max(m_aa, 1) for nv unknowns, and its solve scratch."""
    mm = max(m_aa, 1)
    return Accel(np.empty(nv), np.empty(nv), np.empty(nv), np.zeros((mm, nv)),
                 np.zeros((mm, nv)), np.zeros(nv), np.zeros(nv), np.empty((mm, mm)),
                 np.empty(mm))
