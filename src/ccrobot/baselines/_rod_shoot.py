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

from numba import njit

from ccrobot.beams.material import curvature_from_moment

Rod = namedtuple("Rod", ["sc", "beamp", "mat", "kirchhoff", "ring_pre"])
Rod.__doc__ = (
    "The rod's arrays: force and moment scales sc (2,), beam table beamp (N, N_RB), "
    "material law mat (4,), kirchhoff (bool), ring_pre (N + 1, 4, 4)."
)

# columns of the rod beam table
(RB_ALPHA, RB_H, RB_DL, RB_W, RB_B, RB_EA, RB_KGA, RB_EI_IN, RB_EI_OUT, RB_GJ, RB_STEPS) = range(11)
N_RB = 11


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def _deriv(y, n0, n1, n2, bp, mat, kirchhoff, dy):
    """dy/ds of the flat state y = [p (3), R row-major (9), m (3)]; returns the in-plane
    curvature kappa_in [1/m]."""
    r00, r01, r02 = y[3], y[4], y[5]
    r10, r11, r12 = y[6], y[7], y[8]
    r20, r21, r22 = y[9], y[10], y[11]
    m0, m1, m2 = y[12], y[13], y[14]
    ml0 = r00 * m0 + r10 * m1 + r20 * m2
    ml1 = r01 * m0 + r11 * m1 + r21 * m2
    ml2 = r02 * m0 + r12 * m1 + r22 * m2
    ux = ml0 / bp[RB_EI_OUT]
    uy = curvature_from_moment(ml1, mat[1], mat[2], mat[3], bp[RB_B], bp[RB_W], int(mat[0]))
    uz = ml2 / bp[RB_GJ]
    if kirchhoff:
        v0 = 0.0
        v1 = 0.0
        v2 = 1.0
    else:
        v0 = (r00 * n0 + r10 * n1 + r20 * n2) / bp[RB_KGA]
        v1 = (r01 * n0 + r11 * n1 + r21 * n2) / bp[RB_KGA]
        v2 = 1.0 + (r02 * n0 + r12 * n1 + r22 * n2) / bp[RB_EA]
    dp0 = r00 * v0 + r01 * v1 + r02 * v2
    dp1 = r10 * v0 + r11 * v1 + r12 * v2
    dp2 = r20 * v0 + r21 * v1 + r22 * v2
    dy[0] = dp0
    dy[1] = dp1
    dy[2] = dp2
    # R' = R [u]x: columns R e1 -> R (u x e1) = uz R e2 - uy R e3, etc.
    dy[3] = r01 * uz - r02 * uy
    dy[4] = r02 * ux - r00 * uz
    dy[5] = r00 * uy - r01 * ux
    dy[6] = r11 * uz - r12 * uy
    dy[7] = r12 * ux - r10 * uz
    dy[8] = r10 * uy - r11 * ux
    dy[9] = r21 * uz - r22 * uy
    dy[10] = r22 * ux - r20 * uz
    dy[11] = r20 * uy - r21 * ux
    # m' = -p' x n
    dy[12] = -(dp1 * n2 - dp2 * n1)
    dy[13] = -(dp2 * n0 - dp0 * n2)
    dy[14] = -(dp0 * n1 - dp1 * n0)
    return uy


@njit(cache=True, error_model="numpy")
def _orthonormalize(y):
    """Gram-Schmidt on the columns of R (in y[3:12]), keeping the axis d3 exact."""
    a0, a1, a2 = y[5], y[8], y[11]
    s = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    a0 /= s
    a1 /= s
    a2 /= s
    b0, b1, b2 = y[3], y[6], y[9]
    d = b0 * a0 + b1 * a1 + b2 * a2
    b0 -= d * a0
    b1 -= d * a1
    b2 -= d * a2
    s = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    b0 /= s
    b1 /= s
    b2 /= s
    y[3], y[6], y[9] = b0, b1, b2
    y[5], y[8], y[11] = a0, a1, a2
    y[4] = a1 * b2 - a2 * b1
    y[7] = a2 * b0 - a0 * b2
    y[10] = a0 * b1 - a1 * b0


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def _integrate_beam(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt):
    """Integrate one beam of length bp[RB_H] in bp[RB_STEPS] RK4 steps (y updated in place);
    returns the largest |kappa_in| seen at the stage points [1/m]."""
    kmax = _integrate_span(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, bp[RB_H],
                           int(bp[RB_STEPS]))
    _orthonormalize(y)
    return kmax


@njit(cache=True, error_model="numpy", fastmath={"contract", "nsz"})
def _integrate_span(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, length, steps):
    """Integrate ``length`` [m] of a beam in ``steps`` RK4 steps (y updated in place);
    returns the largest |kappa_in| seen at the stage points [1/m]."""
    ds = length / steps
    kmax = 0.0
    for _ in range(steps):
        ka = _deriv(y, n0, n1, n2, bp, mat, kirchhoff, k1)
        for c in range(15):
            yt[c] = y[c] + 0.5 * ds * k1[c]
        _deriv(yt, n0, n1, n2, bp, mat, kirchhoff, k2)
        for c in range(15):
            yt[c] = y[c] + 0.5 * ds * k2[c]
        _deriv(yt, n0, n1, n2, bp, mat, kirchhoff, k3)
        for c in range(15):
            yt[c] = y[c] + ds * k3[c]
        _deriv(yt, n0, n1, n2, bp, mat, kirchhoff, k4)
        for c in range(15):
            y[c] += ds / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c])
        kmax = max(kmax, abs(ka))
    return kmax


@njit(cache=True, error_model="numpy")
def shoot(x, rod, FL, ML, ext, cab, R_ring, p_ring, kmax, nm_tip, rk, res):
    """Integrate the rod from the base of beam 1 with base unknowns ``x`` (scaled: n0 / sc[0],
    m0 / sc[1]); writes the ring frames, per-beam peak in-plane curvature and tip loads;
    ``res`` (6,) is the scaled wrench left at the tip (zero at a solution).

    Loads on ring k: FL, ML (ring frame, about the ring origin; used by the cantilever checks),
    the external dead loads, and the cable node forces T_j u_j - T_{j-1} u_{j-1} computed from
    the rod's current shape wherever that shape is known when ring k is reached: the incoming
    span (from a proximal node) and spans inside the ring are exact; an outgoing span to a more
    distal ring uses its direction held in ring k's frame (``w_fro`` = T u_local). Tensions are
    held (``T_fro``). ``cab`` = (ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro,
    w_fro, P_node).
    """
    sc, beamp, mat, kirchhoff, ring_pre = rod
    ext_ring, ext_local, ext_force, ext_xi = ext
    y, k1, k2, k3, k4, yt = rk
    ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro, w_fro, P_node = cab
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
        # a point load on this beam (``ext_xi`` in (0, 1), the contact's fraction of the
        # notch): integrate up to it, apply the jump of the internal force and moment,
        # integrate on (the beam's RK4 steps shared out by length)
        on_beam = False
        for e in range(ext_ring.shape[0]):
            if ext_ring[e] == i and 0.0 < ext_xi[e] < 1.0:
                on_beam = True
        if not on_beam:
            kmax[i] = _integrate_beam(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt)
        done = 0.0
        km = 0.0
        H = bp[RB_H]
        steps = int(bp[RB_STEPS])
        left = steps
        for e in range(ext_ring.shape[0]):
            if not on_beam or ext_ring[e] != i or not 0.0 < ext_xi[e] < 1.0:
                continue
            at = dL + ext_xi[e] * (H - 2.0 * dL)  # arc position on the rod beam
            if at <= done:
                at = done
            part = max(1, min(left - 1, int(round(steps * (at - done) / H))))
            if at > done:
                km = max(km, _integrate_span(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4,
                                             yt, at - done, part))
                _orthonormalize(y)
                left -= part
                done = at
            # the point: centreline + section offset (local is in the bending frame)
            q0 = y[3] * ext_local[e, 0] + y[4] * ext_local[e, 1] + y[5] * ext_local[e, 2]
            q1 = y[6] * ext_local[e, 0] + y[7] * ext_local[e, 1] + y[8] * ext_local[e, 2]
            q2 = y[9] * ext_local[e, 0] + y[10] * ext_local[e, 1] + y[11] * ext_local[e, 2]
            f0 = ext_force[e, 0]
            f1 = ext_force[e, 1]
            f2 = ext_force[e, 2]
            n0 -= f0
            n1 -= f1
            n2 -= f2
            y[12] -= q1 * f2 - q2 * f1
            y[13] -= q2 * f0 - q0 * f2
            y[14] -= q0 * f1 - q1 * f0
        if on_beam:
            km = max(km, _integrate_span(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4,
                                         yt, H - done, max(left, 1)))
            _orthonormalize(y)
            kmax[i] = km
        m0 = y[12]
        m1 = y[13]
        m2 = y[14]
        nm_tip[i, 0] = n0
        nm_tip[i, 1] = n1
        nm_tip[i, 2] = n2
        nm_tip[i, 3] = m0
        nm_tip[i, 4] = m1
        nm_tip[i, 5] = m2
        k = i + 1
        for a in range(3):
            e0 = y[3 + 3 * a]
            e1 = y[4 + 3 * a]
            R_ring[k, a, 0] = e0 * ca - e1 * sa
            R_ring[k, a, 1] = e0 * sa + e1 * ca
            R_ring[k, a, 2] = y[5 + 3 * a]
            p_ring[k, a] = y[a] - dL * y[5 + 3 * a]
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
