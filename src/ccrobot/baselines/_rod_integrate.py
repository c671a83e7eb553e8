"""RK4 integration of one notch beam of the Cosserat rod (compiled); the rod equations and
conventions are in :mod:`ccrobot.baselines._rod_kernel`'s docstring.

The flat state is y = [p (3), R row-major (9), m (3)] in the base frame; the internal force
n is constant along a beam between point loads. :func:`integrate_notch` integrates one beam
from its base with the external point loads that lie on it (a contact at its true arc
length); :func:`ring_from_end` turns the state at a beam's end into the distal ring's frame.
"""

from __future__ import annotations

import math

from ccrobot.beams.material import curvature_from_moment
from ccrobot.numerics.jit import inner

# columns of the rod beam table: alpha [rad], effective length h + 2 dL [m], dL [m], w, b [m],
# EA, kGA [N], EI_in, EI_out, GJ [N m^2], RK4 steps, rim radius [m], straight notch gap [m]
(
    RB_ALPHA,
    RB_H,
    RB_DL,
    RB_W,
    RB_B,
    RB_EA,
    RB_KGA,
    RB_EI_IN,
    RB_EI_OUT,
    RB_GJ,
    RB_STEPS,
    RB_RIM,
    RB_GAP,
) = range(13)
N_RB = 13


@inner(fastmath={"contract", "nsz"})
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


@inner
def orthonormalize(y):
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


@inner(fastmath={"contract", "nsz"})
def integrate_beam(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt):
    """Integrate one beam of length bp[RB_H] in bp[RB_STEPS] RK4 steps (y updated in place);
    returns the largest |kappa_in| seen at the stage points [1/m]."""
    kmax = integrate_span(
        y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, bp[RB_H], int(bp[RB_STEPS])
    )
    orthonormalize(y)
    return kmax


@inner(fastmath={"contract", "nsz"})
def integrate_span(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, length, steps):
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


@inner
def integrate_notch(y, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk):
    """Integrate beam ``i`` from its base state ``y`` (updated in place to its end) under the
    internal force (n0, n1, n2) [N], applying the external loads that lie on the beam
    (``ext_xi`` in (0, 1): the contact's fraction of the notch; the beam's RK4 steps shared
    out by length). Returns (largest |kappa_in| [1/m], n0, n1, n2 at the beam's end)."""
    ext_ring, ext_local, ext_force, ext_xi = ext
    k1, k2, k3, k4, yt = rk[1], rk[2], rk[3], rk[4], rk[5]
    on_beam = False
    for e in range(ext_ring.shape[0]):
        if ext_ring[e] == i and 0.0 < ext_xi[e] < 1.0:
            on_beam = True
    if not on_beam:
        return integrate_beam(y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt), n0, n1, n2
    # a point load on this beam: integrate up to it, apply the jump of the internal force and
    # moment, integrate on
    dL = bp[RB_DL]
    done = 0.0
    km = 0.0
    H = bp[RB_H]
    steps = int(bp[RB_STEPS])
    left = steps
    for e in range(ext_ring.shape[0]):
        if ext_ring[e] != i or not 0.0 < ext_xi[e] < 1.0:
            continue
        at = dL + ext_xi[e] * (H - 2.0 * dL)  # arc position on the rod beam
        if at <= done:
            at = done
        part = max(1, min(left - 1, int(round(steps * (at - done) / H))))
        if at > done:
            km = max(
                km,
                integrate_span(
                    y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, at - done, part
                ),
            )
            orthonormalize(y)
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
    km = max(
        km,
        integrate_span(
            y, n0, n1, n2, bp, mat, kirchhoff, k1, k2, k3, k4, yt, H - done, max(left, 1)
        ),
    )
    orthonormalize(y)
    return km, n0, n1, n2


@inner
def ring_from_end(y, bp, R_k, p_k):
    """Frame of the distal ring (R_k (3, 3), origin p_k (3,): its proximal face centre, base
    frame) from the state ``y`` at the end of a beam: the rod frame rotated back by the beam's
    alpha about its axis, the origin dL back along the axis."""
    ca = math.cos(bp[RB_ALPHA])
    sa = math.sin(bp[RB_ALPHA])
    dL = bp[RB_DL]
    for a in range(3):
        e0 = y[3 + 3 * a]
        e1 = y[4 + 3 * a]
        R_k[a, 0] = e0 * ca - e1 * sa
        R_k[a, 1] = e0 * sa + e1 * ca
        R_k[a, 2] = y[5 + 3 * a]
        p_k[a] = y[a] - dL * y[5 + 3 * a]
