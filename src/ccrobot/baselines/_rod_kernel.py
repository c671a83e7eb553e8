"""Compiled kernels of the Cosserat rod baseline (:mod:`ccrobot.baselines.rod`).

The robot is a chain: beam 1, ring 1, beam 2, ..., beam N, ring N (the tip cap). Each beam is a
Simo-Reissner rod (bending about both section axes, torsion, shear, extension), integrated
with fixed-step classical Runge-Kutta (RK4) on the state (p, R, m) in the base frame; the
internal force n is constant inside a beam because every load sits on a ring. Rings are rigid
transforms (the ring is the full tube section, at least ~30x stiffer in bending than a notch
beam; the core model makes the same assumption). Ring 0 is part of the base.

Conventions: n(s), m(s) are the force and the moment (about the backbone point p(s)) that the
distal part exerts on the proximal part, in the base frame. Balance with point loads only:
n' = 0, m' = -p' x n; across a load F at point q: n -> n - F, m -> m - (q - p) x F.
Constitutive law in the section frame R (d1 = bending direction of the beam, d3 = axis):
u = (m1 / EI_out, kappa_in(m2), m3 / GJ) with kappa_in the (superelastic or linear) law of
:mod:`ccrobot.beams.material`, v = (n1 / kGA, n2 / kGA, 1 + n3 / EA) (Reissner) or
v = (0, 0, 1) (Kirchhoff). Kinematics p' = R v, R' = R [u]x.

Why it is fast: the state is a flat 15-vector, every buffer is preallocated once per solve,
and the shooting Jacobian is a forward difference reused while Newton converges fast.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccrobot.beams.material import curvature_from_moment
from ccrobot.cables import cable_spans
from ccrobot.numerics import (
    CONTINUATION_FIRST_STEP,
    CONTINUATION_MAX_STEPS,
    anderson_step,
    next_load_step,
    scale_loads,
    solve_linear_in_place,
)
from ccrobot.statics.status import (
    CONVERGED,
    DIVERGED,
    MAX_ITERATIONS,
    NO_EQUILIBRIUM_ON_LOAD_PATH,
    NON_FINITE,
    SHOOTING_FAILED,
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
    steps = int(bp[RB_STEPS])
    ds = bp[RB_H] / steps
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
    _orthonormalize(y)
    return kmax


@njit(cache=True, error_model="numpy")
def shoot(
    x,
    sc,
    beamp,
    mat,
    kirchhoff,
    ring_pre,
    FL,
    ML,
    ext_ring,
    ext_local,
    ext_force,
    cab,
    R_ring,
    p_ring,
    kmax,
    nm_tip,
    y,
    k1,
    k2,
    k3,
    k4,
    yt,
    res,
):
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
        kmax[i] = _integrate_beam(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt)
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
            if ext_ring[e] != k:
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


@njit(cache=True, error_model="numpy")
def cable_loads(
    R_ring,
    p_ring,
    node_ring,
    node_local,
    n_nodes,
    tensions,
    unloading,
    mu,
    P_node,
    u_span,
    L_span,
    T_span,
    FL,
    ML,
):
    """Cable nodes, spans and capstan tensions at the shape (R_ring, p_ring), and the resulting
    node forces T_j u_j - T_{j-1} u_{j-1} summed per ring in the ring frame (FL) with their
    moments about the ring origin (ML). The routing and friction are the core's
    (:func:`ccrobot.statics.kernel.cable_spans`)."""
    for k in range(FL.shape[0]):
        for c in range(3):
            FL[k, c] = 0.0
            ML[k, c] = 0.0
    # the core's routing, deflection angles and capstan law, every span's tension
    cable_spans(
        R_ring,
        p_ring,
        node_ring,
        node_local,
        n_nodes,
        tensions,
        unloading,
        mu,
        P_node,
        u_span,
        L_span,
        T_span,
        np.empty_like(L_span),
        True,
    )
    for a in range(node_ring.shape[0]):
        nn = n_nodes[a]
        for j in range(nn):
            f0 = 0.0
            f1 = 0.0
            f2 = 0.0
            if j < nn - 1:
                t = T_span[a, j]
                f0 += t * u_span[a, j, 0]
                f1 += t * u_span[a, j, 1]
                f2 += t * u_span[a, j, 2]
            if j > 0:
                t = T_span[a, j - 1]
                f0 -= t * u_span[a, j - 1, 0]
                f1 -= t * u_span[a, j - 1, 1]
                f2 -= t * u_span[a, j - 1, 2]
            k = node_ring[a, j]
            fl0 = R_ring[k, 0, 0] * f0 + R_ring[k, 1, 0] * f1 + R_ring[k, 2, 0] * f2
            fl1 = R_ring[k, 0, 1] * f0 + R_ring[k, 1, 1] * f1 + R_ring[k, 2, 1] * f2
            fl2 = R_ring[k, 0, 2] * f0 + R_ring[k, 1, 2] * f1 + R_ring[k, 2, 2] * f2
            q0 = node_local[a, j, 0]
            q1 = node_local[a, j, 1]
            q2 = node_local[a, j, 2]
            FL[k, 0] += fl0
            FL[k, 1] += fl1
            FL[k, 2] += fl2
            ML[k, 0] += q1 * fl2 - q2 * fl1
            ML[k, 1] += q2 * fl0 - q0 * fl2
            ML[k, 2] += q0 * fl1 - q1 * fl0


@njit(cache=True, error_model="numpy")
def _equilibrium_guess(
    R_ring, p_ring, beamp, ring_pre, FL, ML, ext_ring, ext_local, ext_force, sc, x
):
    """Base unknowns that balance all loads on rings 1..N for the shape (R_ring, p_ring):
    exact at a solution, a good start elsewhere."""
    N = beamp.shape[0]
    # base point of beam 1 (ring 0 is the identity)
    bpt = np.empty(3)
    for a in range(3):
        bpt[a] = ring_pre[0, a, 3] - beamp[0, RB_DL] * ring_pre[0, a, 2]
    b0 = bpt[0]
    b1 = bpt[1]
    b2 = bpt[2]
    F = np.zeros(3)
    M = np.zeros(3)
    for k in range(1, N + 1):
        f = np.zeros(3)
        mm = np.zeros(3)
        for a in range(3):
            for c in range(3):
                f[a] += R_ring[k, a, c] * FL[k, c]
                mm[a] += R_ring[k, a, c] * ML[k, c]
        r0 = p_ring[k, 0] - b0
        r1 = p_ring[k, 1] - b1
        r2 = p_ring[k, 2] - b2
        F += f
        M[0] += mm[0] + r1 * f[2] - r2 * f[1]
        M[1] += mm[1] + r2 * f[0] - r0 * f[2]
        M[2] += mm[2] + r0 * f[1] - r1 * f[0]
        for e in range(ext_ring.shape[0]):
            if ext_ring[e] != k:
                continue
            q = np.zeros(3)
            for a in range(3):
                q[a] = p_ring[k, a] - bpt[a]
                for c in range(3):
                    q[a] += R_ring[k, a, c] * ext_local[e, c]
            fe = ext_force[e]
            F += fe
            M[0] += q[1] * fe[2] - q[2] * fe[1]
            M[1] += q[2] * fe[0] - q[0] * fe[2]
            M[2] += q[0] * fe[1] - q[1] * fe[0]
    for c in range(3):
        x[c] = F[c] / sc[0]
        x[3 + c] = M[c] / sc[1]


@njit(cache=True, error_model="numpy")
def _lu_solve(J, r, dx, A):
    """dx = -J^-1 r (6 x 6, partial pivoting); False if singular."""
    n = r.shape[0]
    for a in range(n):
        for c in range(n):
            A[a, c] = J[a, c]
        dx[a] = -r[a]
    return solve_linear_in_place(A, dx, n)


@njit(cache=True, error_model="numpy")
def _maxabs(v):
    s = 0.0
    for c in range(v.shape[0]):
        a = abs(v[c])
        if not (a < np.inf):
            return np.inf
        if a > s:
            s = a
    return s


@njit(cache=True, error_model="numpy")
def _shape_change(R_a, p_a, R_b, p_b, length_scale):
    d = 0.0
    for k in range(R_a.shape[0]):
        for a in range(3):
            for c in range(3):
                d = max(d, abs(R_a[k, a, c] - R_b[k, a, c]))
            d = max(d, abs(p_a[k, a] - p_b[k, a]) / length_scale)
    return d


@njit(cache=True, error_model="numpy")
def _newton(
    x,
    sc,
    beamp,
    mat,
    kirchhoff,
    ring_pre,
    FL,
    ML,
    ext_ring,
    ext_local,
    ext_force,
    cab,
    R_t,
    p_t,
    kmax,
    nm_tip,
    R_s,
    p_s,
    km_s,
    nm_s,
    y,
    k1,
    k2,
    k3,
    k4,
    yt,
    r0,
    rt,
    xt,
    dx,
    J,
    A,
    tol,
    max_steps,
    jac_state,
):
    """Newton shooting on the 6 base unknowns with the ring loads (FL, ML) held in the ring
    frames. ``jac_state[0]`` > 0 means J holds a usable Jacobian (reused while Newton contracts
    by 4x per step, recomputed otherwise). On return (R_t, p_t) is the shape at ``x``.
    Returns (steps, |tip wrench|, ok)."""
    shoot(
        x,
        sc,
        beamp,
        mat,
        kirchhoff,
        ring_pre,
        FL,
        ML,
        ext_ring,
        ext_local,
        ext_force,
        cab,
        R_t,
        p_t,
        kmax,
        nm_tip,
        y,
        k1,
        k2,
        k3,
        k4,
        yt,
        r0,
    )
    wrench = _maxabs(r0)
    if not (wrench < np.inf):
        return 0, wrench, False
    prev = np.inf
    steps = 0
    while wrench >= tol and steps < max_steps:
        steps += 1
        if jac_state[0] <= 0 or wrench > 0.25 * prev:
            for c in range(6):
                xt[:] = x
                h = 1e-7 * max(1.0, abs(x[c]))
                xt[c] += h
                shoot(
                    xt,
                    sc,
                    beamp,
                    mat,
                    kirchhoff,
                    ring_pre,
                    FL,
                    ML,
                    ext_ring,
                    ext_local,
                    ext_force,
                    cab,
                    R_s,
                    p_s,
                    km_s,
                    nm_s,
                    y,
                    k1,
                    k2,
                    k3,
                    k4,
                    yt,
                    rt,
                )
                for a in range(6):
                    J[a, c] = (rt[a] - r0[a]) / h
            jac_state[0] = 1
            jac_state[1] += 1
        prev = wrench
        if not _lu_solve(J, r0, dx, A):
            return steps, wrench, False
        t = 1.0
        accepted = False
        for _ in range(12):
            for c in range(6):
                xt[c] = x[c] + t * dx[c]
            shoot(
                xt,
                sc,
                beamp,
                mat,
                kirchhoff,
                ring_pre,
                FL,
                ML,
                ext_ring,
                ext_local,
                ext_force,
                cab,
                R_s,
                p_s,
                km_s,
                nm_s,
                y,
                k1,
                k2,
                k3,
                k4,
                yt,
                rt,
            )
            wt = _maxabs(rt)
            if wt < wrench:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            jac_state[0] = 0
            return steps, wrench, False
        x[:] = xt
        r0[:] = rt
        wrench = wt
        R_t[:] = R_s
        p_t[:] = p_s
        kmax[:] = km_s
        nm_tip[:] = nm_s
    return steps, wrench, wrench < tol


@njit(cache=True, error_model="numpy")
def _held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w):
    """w[a, j] = T_j u_j in the frame of node j's ring (the held outgoing span forces)."""
    for a in range(node_ring.shape[0]):
        for j in range(node_ring.shape[1]):
            for c in range(3):
                w[a, j, c] = 0.0
            if j >= n_nodes[a] - 1:
                continue
            k = node_ring[a, j]
            for c in range(3):
                w[a, j, c] = T_span[a, j] * (
                    R_ring[k, 0, c] * u_span[a, j, 0]
                    + R_ring[k, 1, c] * u_span[a, j, 1]
                    + R_ring[k, 2, c] * u_span[a, j, 2]
                )


@njit(cache=True, error_model="numpy")
def _iterate(
    tensions,
    unloading,
    ext_ring,
    ext_local,
    ext_force,
    beamp,
    mat,
    kirchhoff,
    ring_pre,
    ring_ptr,
    rn_a,
    rn_j,
    node_ring,
    node_local,
    n_nodes,
    mu,
    sc,
    tol,
    max_iter,
    m_aa,
    R_ring,
    p_ring,
    x,
    kmax,
    nm_tip,
    P_node,
    u_span,
    L_span,
    T_span,
):
    """Outer fixed point on the held cable quantities, Anderson-accelerated as in the core,
    around an inner Newton shooting solve.

    Held between outer iterations: the span tensions and the direction of each span that
    leaves a ring toward a more distal ring (in that ring's frame); everything else about the
    cable loads is recomputed from the shape inside every shooting pass (see :func:`shoot`).
    One outer iteration: Newton-solve the rod for the held quantities h (to a tolerance tied
    to the outer residual), recompute them exactly from the new shape, g(h), and mix. Stop when
    max |g(h) - h| / (EI/h^2 of beam 1) < tol and the tip wrench is below tol. On entry
    (R_ring, p_ring) is the start shape; on return the last shape. Returns (status, Newton
    steps, residual)."""
    N = beamp.shape[0]
    nc = node_ring.shape[0]
    Jn = node_ring.shape[1]
    nv = nc * Jn * 3
    FL = np.zeros((N + 1, 3))
    ML = np.zeros((N + 1, 3))
    R_s = np.empty_like(R_ring)
    p_s = np.empty_like(p_ring)
    km_s = np.empty_like(kmax)
    nm_s = np.empty_like(nm_tip)
    y = np.empty(15)
    k1 = np.empty(15)
    k2 = np.empty(15)
    k3 = np.empty(15)
    k4 = np.empty(15)
    yt = np.empty(15)
    r0 = np.empty(6)
    rt = np.empty(6)
    xt = np.empty(6)
    dx = np.empty(6)
    J = np.empty((6, 6))
    A6 = np.empty((6, 6))
    jac_state = np.zeros(2, dtype=np.int64)
    mm = max(m_aa, 1)
    w = np.zeros((nc, Jn, 3))
    w_new = np.zeros((nc, Jn, 3))
    T_fro = np.zeros((nc, Jn))
    P_sc = np.zeros((nc, Jn, 3))
    wf = w.reshape(nv)
    gf = w_new.reshape(nv)
    lf = np.empty(nv)
    l_next = np.empty(nv)
    F_hist = np.zeros((mm, nv))
    G_hist = np.zeros((mm, nv))
    f_prev = np.zeros(nv)
    g_prev = np.zeros(nv)
    Aa = np.empty((mm, mm))
    rhs = np.empty(mm)
    n_hist = -1
    head = 0
    cab = (ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro, w, P_sc)
    cable_loads(
        R_ring,
        p_ring,
        node_ring,
        node_local,
        n_nodes,
        tensions,
        unloading,
        mu,
        P_node,
        u_span,
        L_span,
        T_span,
        FL,
        ML,
    )
    _equilibrium_guess(
        R_ring, p_ring, beamp, ring_pre, FL, ML, ext_ring, ext_local, ext_force, sc, x
    )
    FL[:] = 0.0
    ML[:] = 0.0
    _held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w)
    T_fro[:] = T_span
    best = np.inf
    res = np.inf
    total = 0
    inner_tol = 1e-3
    for it in range(1, max_iter + 1):
        steps, wrench, ok = _newton(
            x,
            sc,
            beamp,
            mat,
            kirchhoff,
            ring_pre,
            FL,
            ML,
            ext_ring,
            ext_local,
            ext_force,
            cab,
            R_ring,
            p_ring,
            kmax,
            nm_tip,
            R_s,
            p_s,
            km_s,
            nm_s,
            y,
            k1,
            k2,
            k3,
            k4,
            yt,
            r0,
            rt,
            xt,
            dx,
            J,
            A6,
            max(0.1 * tol, inner_tol),
            30,
            jac_state,
        )
        total += steps
        if not (wrench < np.inf):
            return NON_FINITE, total, np.inf
        cable_loads(
            R_ring,
            p_ring,
            node_ring,
            node_local,
            n_nodes,
            tensions,
            unloading,
            mu,
            P_node,
            u_span,
            L_span,
            T_span,
            FL,
            ML,
        )
        FL[:] = 0.0
        ML[:] = 0.0
        _held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w_new)
        d = 0.0
        for v in range(nv):
            lf[v] = wf[v] / sc[0]
            gf[v] /= sc[0]
            d = max(d, abs(gf[v] - lf[v]))
        if not (d < np.inf):
            return NON_FINITE, total, np.inf
        res = max(d, wrench)
        if res < tol:
            return CONVERGED, total, res
        if res > 1e6 * max(best, tol):
            return DIVERGED, total, res
        if not ok and wrench > 1e3 * max(best, tol):
            return SHOOTING_FAILED, total, res
        if it == max_iter:
            return MAX_ITERATIONS, total, res
        if m_aa > 0:
            if res > 10.0 * best:
                n_hist = -1
                head = 0
            n_hist, head = anderson_step(
                lf, gf, F_hist, G_hist, f_prev, g_prev, n_hist, head, mm, l_next, Aa, rhs
            )
        else:
            l_next[:] = gf
        best = min(best, res)
        inner_tol = 0.01 * d
        for v in range(nv):
            wf[v] = l_next[v] * sc[0]
        for a in range(nc):
            for jj in range(Jn):
                T_fro[a, jj] = T_span[a, jj] if jj < n_nodes[a] - 1 else 0.0
                if jj < n_nodes[a] - 1 and node_ring[a, jj + 1] != node_ring[a, jj]:
                    T_fro[a, jj] = math.sqrt(w[a, jj, 0] ** 2 + w[a, jj, 1] ** 2 + w[a, jj, 2] ** 2)
    return MAX_ITERATIONS, total, res


@njit(cache=True, error_model="numpy")
def solve_element(
    tensions,
    unloading,
    ext_ring,
    ext_local,
    ext_force,
    beamp,
    mat,
    kirchhoff,
    ring_pre,
    ring_ptr,
    rn_a,
    rn_j,
    node_ring,
    node_local,
    n_nodes,
    mu,
    sc,
    tol,
    max_iter,
    m_aa,
    continuation,
    R_ring,
    p_ring,
    x,
    kmax,
    nm_tip,
    P_node,
    u_span,
    L_span,
    T_span,
):
    """One load case: a direct attempt from the given shape, then (if it fails) load
    continuation like the core (lambda from 0.25, doubled on success, halved on failure,
    at most 24 steps). Returns (status, Newton steps, residual, load fraction): the status is
    NO_EQUILIBRIUM_ON_LOAD_PATH, with the last converged lambda (< 1), when continuation does
    not reach the full load."""
    R0 = R_ring.copy()
    p0 = p_ring.copy()
    status, total, res = _iterate(
        tensions,
        unloading,
        ext_ring,
        ext_local,
        ext_force,
        beamp,
        mat,
        kirchhoff,
        ring_pre,
        ring_ptr,
        rn_a,
        rn_j,
        node_ring,
        node_local,
        n_nodes,
        mu,
        sc,
        tol,
        max_iter,
        m_aa,
        R_ring,
        p_ring,
        x,
        kmax,
        nm_tip,
        P_node,
        u_span,
        L_span,
        T_span,
    )
    if status == CONVERGED or not continuation:
        return status, total, res, 1.0
    R_ok = R0
    p_ok = p0
    t_s = tensions.copy()
    f_s = ext_force.copy()
    lam = 0.0
    step = CONTINUATION_FIRST_STEP
    lam_try = 0.0
    for _ in range(CONTINUATION_MAX_STEPS):
        lam_try = min(1.0, lam + step)
        scale_loads(lam_try, tensions, ext_force, t_s, f_s)
        R_ring[:] = R_ok
        p_ring[:] = p_ok
        status, it, res = _iterate(
            t_s,
            unloading,
            ext_ring,
            ext_local,
            f_s,
            beamp,
            mat,
            kirchhoff,
            ring_pre,
            ring_ptr,
            rn_a,
            rn_j,
            node_ring,
            node_local,
            n_nodes,
            mu,
            sc,
            tol,
            max_iter,
            m_aa,
            R_ring,
            p_ring,
            x,
            kmax,
            nm_tip,
            P_node,
            u_span,
            L_span,
            T_span,
        )
        total += it
        if status == CONVERGED:
            if lam_try == 1.0:
                return status, total, res, 1.0
            R_ok = R_ring.copy()
            p_ok = p_ring.copy()
        lam, step = next_load_step(lam, lam_try, step, status == CONVERGED)
    return NO_EQUILIBRIUM_ON_LOAD_PATH, total, res, lam


@njit(cache=True, error_model="numpy")
def solve_batch(
    tensions,
    unloading,
    ext_ring,
    ext_local,
    ext_force,
    beamp,
    mat,
    kirchhoff,
    ring_pre,
    ring_ptr,
    rn_a,
    rn_j,
    node_ring,
    node_local,
    n_nodes,
    mu,
    sc,
    tol,
    max_iter,
    m_aa,
    continuation,
    R_ring,
    p_ring,
    x,
    kmax,
    nm_tip,
    P_node,
    u_span,
    L_span,
    T_span,
    codes,
    resid,
    fraction,
):
    """Every case of a batch in this thread; per-case arrays have a leading axis B."""
    for b in range(tensions.shape[0]):
        st, it, res, lam = solve_element(
            tensions[b],
            unloading[b],
            ext_ring[b],
            ext_local[b],
            ext_force[b],
            beamp,
            mat,
            kirchhoff,
            ring_pre,
            ring_ptr,
            rn_a,
            rn_j,
            node_ring,
            node_local,
            n_nodes,
            mu,
            sc,
            tol,
            max_iter,
            m_aa,
            continuation,
            R_ring[b],
            p_ring[b],
            x[b],
            kmax[b],
            nm_tip[b],
            P_node[b],
            u_span[b],
            L_span[b],
            T_span[b],
        )
        codes[b, 0] = st
        codes[b, 1] = it
        resid[b] = res
        fraction[b] = lam
