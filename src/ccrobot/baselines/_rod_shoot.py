"""Shooting integration of the Cosserat rod through the notch pattern (compiled); the rod
equations and conventions are in :mod:`ccrobot.baselines._rod_kernel`'s docstring.

``shoot`` integrates beam by beam with RK4 on the flat state y = [p (3), R row-major (9),
m (3)], applies every ring's loads and returns the wrench left at the tip. Its structured
arguments: ``rod`` = :class:`Rod` (scales, beam table, material law, Kirchhoff flag, ring
transforms), ``ext`` = (ext_ring, ext_local, ext_force, ext_xi), ``rk`` = six (15,) RK4 buffers,
``cab`` = the held cable quantities (see :func:`shoot`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ccrobot.numerics.jit import inner

from ._rod_integrate import (
    N_RB,
    RB_ALPHA,
    RB_B,
    RB_DL,
    RB_EA,
    RB_EI_IN,
    RB_EI_OUT,
    RB_GAP,
    RB_GJ,
    RB_H,
    RB_KGA,
    RB_RIM,
    RB_STEPS,
    RB_W,
    ring_from_end,
)
from ._rod_rims import notch_with_rims, rim_points

Rod = namedtuple("Rod", ["sc", "beamp", "mat", "kirchhoff", "ring_pre"])
Rod.__doc__ = (
    "The rod's arrays: force and moment scales sc (2,), beam table beamp (N, N_RB), "
    "material law mat (4,), kirchhoff (bool), ring_pre (N + 1, 4, 4)."
)

__all__ = [
    "N_RB",
    "RB_ALPHA",
    "RB_B",
    "RB_DL",
    "RB_EA",
    "RB_EI_IN",
    "RB_EI_OUT",
    "RB_GAP",
    "RB_GJ",
    "RB_H",
    "RB_KGA",
    "RB_RIM",
    "RB_STEPS",
    "RB_W",
    "Rod",
    "held_rim_points",
    "shoot",
]


@njit(cache=True, error_model="numpy")
def shoot(x, rod, FL, ML, ext, cab, R_ring, p_ring, kmax, nm_tip, rim, rk, res):
    """Integrate the rod from the base of beam 1 with base unknowns ``x`` (scaled: n0 / sc[0],
    m0 / sc[1]); writes the ring frames, per-beam peak in-plane curvature and tip loads;
    ``res`` (6,) is the scaled wrench left at the tip (zero at a solution).

    Loads on ring k: FL, ML (ring frame, about the ring origin; used by the cantilever checks),
    the external dead loads, and the cable node forces T_j u_j - T_{j-1} u_{j-1} computed from
    the rod's current shape wherever that shape is known when ring k is reached: the incoming
    span (from a proximal node) and spans inside the ring are exact; an outgoing span to a more
    distal ring uses its direction held in ring k's frame (``w_fro`` = T u_local). Tensions are
    held (``T_fro``). ``cab`` = (ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro,
    w_fro, P_node, rim_q, rims): ``rim_q`` (N, 2, 3) the held rim contact points
    (:func:`held_rim_points`).

    With ``rims`` the rims of each notch are a unilateral contact solved inside the pass
    (:func:`ccrobot.baselines._rod_rims.notch_with_rims`; without, the rims are ignored and only
    their gaps measured); ``rim`` (N, 3) receives per beam the rim force [N], the smaller rim
    gap [m] and 1.0 where the rim force could not be found.
    ``rk`` = eight (15,) buffers (the state, five RK4 stages, the state at a beam's base and,
    in its first 3 entries, the rim contact point).
    """
    sc, beamp, mat, kirchhoff, ring_pre = rod
    ext_ring, ext_local, ext_force, ext_xi = ext
    y = rk[0]
    y0 = rk[6]
    Q = rk[7]
    ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro, w_fro, P_node, rim_q, rims = cab
    N = beamp.shape[0]
    n0 = x[0] * sc[0]
    n1 = x[1] * sc[0]
    n2 = x[2] * sc[0]
    m0 = x[3] * sc[1]
    m1 = x[4] * sc[1]
    m2 = x[5] * sc[1]
    for a in range(3):
        for c in range(3):
            R_ring[0, a, c] = 1.0 if a == c else 0.0
        p_ring[0, a] = 0.0
    for q in range(ring_ptr[0], ring_ptr[1]):  # nodes on the base ring
        for c in range(3):
            P_node[rn_a[q], rn_j[q], c] = node_local[rn_a[q], rn_j[q], c]
    for i in range(N):
        bp = beamp[i]
        ca = math.cos(bp[RB_ALPHA])
        sa = math.sin(bp[RB_ALPHA])
        dL = bp[RB_DL]
        # bending frame of the beam base: R_ring[i] ring_pre[i] rz(alpha), shifted back by dL
        for a in range(3):
            rb0 = (
                R_ring[i, a, 0] * ring_pre[i, 0, 0]
                + R_ring[i, a, 1] * ring_pre[i, 1, 0]
                + R_ring[i, a, 2] * ring_pre[i, 2, 0]
            )
            rb1 = (
                R_ring[i, a, 0] * ring_pre[i, 0, 1]
                + R_ring[i, a, 1] * ring_pre[i, 1, 1]
                + R_ring[i, a, 2] * ring_pre[i, 2, 1]
            )
            rb2 = (
                R_ring[i, a, 0] * ring_pre[i, 0, 2]
                + R_ring[i, a, 1] * ring_pre[i, 1, 2]
                + R_ring[i, a, 2] * ring_pre[i, 2, 2]
            )
            pb = (
                p_ring[i, a]
                + R_ring[i, a, 0] * ring_pre[i, 0, 3]
                + R_ring[i, a, 1] * ring_pre[i, 1, 3]
                + R_ring[i, a, 2] * ring_pre[i, 2, 3]
            )
            y[3 + 3 * a] = rb0 * ca + rb1 * sa
            y[4 + 3 * a] = -rb0 * sa + rb1 * ca
            y[5 + 3 * a] = rb2
            y[a] = pb - dL * rb2
        if i > 0:  # moment from the ring origin to the beam base point
            d0 = y[0] - p_ring[i, 0]
            d1 = y[1] - p_ring[i, 1]
            d2 = y[2] - p_ring[i, 2]
            m0 -= d1 * n2 - d2 * n1
            m1 -= d2 * n0 - d0 * n2
            m2 -= d0 * n1 - d1 * n0
        y[12] = m0
        y[13] = m1
        y[14] = m2
        # the notch: its beam (with any point load on it at its true arc length) and its
        # rims as a unilateral contact (:mod:`ccrobot.baselines._rod_rims`)
        km, n0, n1, n2, f_rim, gap, failed = notch_with_rims(
            y, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk, rim_q[i], Q, rims
        )
        kmax[i] = km
        rim[i, 0] = f_rim
        rim[i, 1] = gap
        rim[i, 2] = 1.0 if failed else 0.0
        m0 = y[12]
        m1 = y[13]
        m2 = y[14]
        if f_rim != 0.0:
            # the cut wrench at the beam's end is the section's plus the rim's: the rim
            # force f_rim e_z,p on the distal ring at the contact point Q (its reaction on the
            # proximal ring is in the section loads the beam was integrated with)
            f0 = f_rim * y0[5]
            f1 = f_rim * y0[8]
            f2 = f_rim * y0[11]
            n0 -= f0
            n1 -= f1
            n2 -= f2
            d0 = Q[0] - y[0]
            d1 = Q[1] - y[1]
            d2 = Q[2] - y[2]
            m0 -= d1 * f2 - d2 * f1
            m1 -= d2 * f0 - d0 * f2
            m2 -= d0 * f1 - d1 * f0
        nm_tip[i, 0] = n0
        nm_tip[i, 1] = n1
        nm_tip[i, 2] = n2
        nm_tip[i, 3] = m0
        nm_tip[i, 4] = m1
        nm_tip[i, 5] = m2
        k = i + 1
        ring_from_end(y, bp, R_ring[k], p_ring[k])
        d0 = p_ring[k, 0] - y[0]
        d1 = p_ring[k, 1] - y[1]
        d2 = p_ring[k, 2] - y[2]
        m0 -= d1 * n2 - d2 * n1
        m1 -= d2 * n0 - d0 * n2
        m2 -= d0 * n1 - d1 * n0
        # generic ring loads (ring frame), cable node forces, external dead loads
        for a in range(3):
            f = R_ring[k, a, 0] * FL[k, 0] + R_ring[k, a, 1] * FL[k, 1] + R_ring[k, a, 2] * FL[k, 2]
            mm = (
                R_ring[k, a, 0] * ML[k, 0] + R_ring[k, a, 1] * ML[k, 1] + R_ring[k, a, 2] * ML[k, 2]
            )
            if a == 0:
                n0 -= f
                m0 -= mm
            elif a == 1:
                n1 -= f
                m1 -= mm
            else:
                n2 -= f
                m2 -= mm
        for q in range(ring_ptr[k], ring_ptr[k + 1]):
            a = rn_a[q]
            j = rn_j[q]
            nn = n_nodes[a]
            P0 = p_ring[k, 0]
            P1 = p_ring[k, 1]
            P2 = p_ring[k, 2]
            for c in range(3):
                P0 += R_ring[k, 0, c] * node_local[a, j, c]
                P1 += R_ring[k, 1, c] * node_local[a, j, c]
                P2 += R_ring[k, 2, c] * node_local[a, j, c]
            P_node[a, j, 0] = P0
            P_node[a, j, 1] = P1
            P_node[a, j, 2] = P2
            f0 = 0.0
            f1 = 0.0
            f2 = 0.0
            if j > 0:  # incoming span: both ends known, exact direction
                d0 = P0 - P_node[a, j - 1, 0]
                d1 = P1 - P_node[a, j - 1, 1]
                d2 = P2 - P_node[a, j - 1, 2]
                t = T_fro[a, j - 1] / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                f0 -= t * d0
                f1 -= t * d1
                f2 -= t * d2
            if j < nn - 1:
                if node_ring[a, j + 1] == k:  # span inside this ring: exact
                    d0 = -P0 + p_ring[k, 0]
                    d1 = -P1 + p_ring[k, 1]
                    d2 = -P2 + p_ring[k, 2]
                    for c in range(3):
                        d0 += R_ring[k, 0, c] * node_local[a, j + 1, c]
                        d1 += R_ring[k, 1, c] * node_local[a, j + 1, c]
                        d2 += R_ring[k, 2, c] * node_local[a, j + 1, c]
                    t = T_fro[a, j] / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                    f0 += t * d0
                    f1 += t * d1
                    f2 += t * d2
                else:  # to a distal ring: direction held in this ring's frame
                    for c in range(3):
                        f0 += R_ring[k, 0, c] * w_fro[a, j, c]
                        f1 += R_ring[k, 1, c] * w_fro[a, j, c]
                        f2 += R_ring[k, 2, c] * w_fro[a, j, c]
            r0 = P0 - p_ring[k, 0]
            r1 = P1 - p_ring[k, 1]
            r2 = P2 - p_ring[k, 2]
            n0 -= f0
            n1 -= f1
            n2 -= f2
            m0 -= r1 * f2 - r2 * f1
            m1 -= r2 * f0 - r0 * f2
            m2 -= r0 * f1 - r1 * f0
        for e in range(ext_ring.shape[0]):
            if ext_ring[e] != k or ext_xi[e] != 0.0:
                continue
            q0 = (
                R_ring[k, 0, 0] * ext_local[e, 0]
                + R_ring[k, 0, 1] * ext_local[e, 1]
                + R_ring[k, 0, 2] * ext_local[e, 2]
            )
            q1 = (
                R_ring[k, 1, 0] * ext_local[e, 0]
                + R_ring[k, 1, 1] * ext_local[e, 1]
                + R_ring[k, 1, 2] * ext_local[e, 2]
            )
            q2 = (
                R_ring[k, 2, 0] * ext_local[e, 0]
                + R_ring[k, 2, 1] * ext_local[e, 1]
                + R_ring[k, 2, 2] * ext_local[e, 2]
            )
            f0 = ext_force[e, 0]
            f1 = ext_force[e, 1]
            f2 = ext_force[e, 2]
            n0 -= f0
            n1 -= f1
            n2 -= f2
            m0 -= q1 * f2 - q2 * f1
            m1 -= q2 * f0 - q0 * f2
            m2 -= q0 * f1 - q1 * f0
    # from the last ring's origin to the tip frame origin
    d0 = (
        R_ring[N, 0, 0] * ring_pre[N, 0, 3]
        + R_ring[N, 0, 1] * ring_pre[N, 1, 3]
        + R_ring[N, 0, 2] * ring_pre[N, 2, 3]
    )
    d1 = (
        R_ring[N, 1, 0] * ring_pre[N, 0, 3]
        + R_ring[N, 1, 1] * ring_pre[N, 1, 3]
        + R_ring[N, 1, 2] * ring_pre[N, 2, 3]
    )
    d2 = (
        R_ring[N, 2, 0] * ring_pre[N, 0, 3]
        + R_ring[N, 2, 1] * ring_pre[N, 1, 3]
        + R_ring[N, 2, 2] * ring_pre[N, 2, 3]
    )
    m0 -= d1 * n2 - d2 * n1
    m1 -= d2 * n0 - d0 * n2
    m2 -= d0 * n1 - d1 * n0
    res[0] = n0 / sc[0]
    res[1] = n1 / sc[0]
    res[2] = n2 / sc[0]
    res[3] = m0 / sc[1]
    res[4] = m1 / sc[1]
    res[5] = m2 / sc[1]


@inner
def held_rim_points(R_ring, p_ring, rod, rim_q):
    """The rim points of every notch (rim_q (N, 2, 3): sides +1, -1, proximal face bending
    frame, from the face centre [m]) at the shape (R_ring, p_ring), the held contact points of
    the next shooting passes (:func:`ccrobot.baselines._rod_rims.rim_points`)."""
    sc, beamp, mat, kirchhoff, ring_pre = rod
    y0 = np.empty(15)
    y = np.empty(15)
    for i in range(beamp.shape[0]):
        bp = beamp[i]
        ca = math.cos(bp[RB_ALPHA])
        sa = math.sin(bp[RB_ALPHA])
        dL = bp[RB_DL]
        for a in range(3):
            rb0 = 0.0
            rb1 = 0.0
            rb2 = 0.0
            pb = p_ring[i, a]
            for c in range(3):
                rb0 += R_ring[i, a, c] * ring_pre[i, c, 0]
                rb1 += R_ring[i, a, c] * ring_pre[i, c, 1]
                rb2 += R_ring[i, a, c] * ring_pre[i, c, 2]
                pb += R_ring[i, a, c] * ring_pre[i, c, 3]
            y0[3 + 3 * a] = rb0 * ca + rb1 * sa
            y0[4 + 3 * a] = -rb0 * sa + rb1 * ca
            y0[5 + 3 * a] = rb2
            y0[a] = pb - dL * rb2
            # the distal ring's bending frame and its beam end point
            e0 = R_ring[i + 1, a, 0] * ca + R_ring[i + 1, a, 1] * sa
            e1 = -R_ring[i + 1, a, 0] * sa + R_ring[i + 1, a, 1] * ca
            y[3 + 3 * a] = e0
            y[4 + 3 * a] = e1
            y[5 + 3 * a] = R_ring[i + 1, a, 2]
            y[a] = p_ring[i + 1, a] + dL * R_ring[i + 1, a, 2]
        rim_points(y0, y, bp, rim_q[i])
