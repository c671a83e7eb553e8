"""The rims of a notch in the Cosserat rod (compiled): the gap between the rims of the two rings
at the ends of a notch beam, taken from the rings' poses the rod computes, and the rim force
that keeps it from closing below zero (a unilateral contact, solved per notch inside each
shooting pass). The rod equations and conventions are in
:mod:`ccrobot.baselines._rod_kernel`'s docstring; the model in ``docs/baselines.md``.

Geometry of beam i (the rod beam runs from dL inside ring i to dL inside ring i + 1): the
proximal face is the beam's base face, centre P_p, bending frame (e_x, e_y, e_z)_p; the distal
face is ring i + 1's proximal face, centre P_d, bending frame e_x,d. The rim point of side s
(+1 / -1: the bending frame's +-x) of the distal ring is Q_s = P_d + s r_rim e_x,d, and the gap
on that side its distance from the proximal rim plane along the proximal face normal,

    g_s = e_z,p . (Q_s - P_p) - h + h_gap        (h = the notch beam's height),

which for in-plane bending is the core's g = z -+ r_rim sin(theta) - dL cos(theta) - dL - h +
h_gap (docs/model.md). The notch closes on the side s with the smaller gap.

The rim force N >= 0 acts between the rings at the contact point Q (the distal rim point on
the proximal rim plane): +N e_z,p on ring i + 1 and -N e_z,p on ring i, an internal pair (its
net force and moment are zero by construction: both halves are applied at the same point).
Across the notch the cut wrench is then the beam's section wrench plus the rim's, so with the
total (n, m) at the beam's base the section carries n + N e_z,p and m + (Q - p) x N e_z,p. For
a given base wrench the gap depends on this notch's N only, so the complementarity
g >= 0, N >= 0, g N = 0 is solved per notch, exactly (to round-off), by a 1-D root find
(bracketing, then Illinois regula falsi) each time the shooting pass reaches the notch; the
Newton shooting then sees the base wrench only. The contact point Q is held in the proximal
face's bending frame (per side, ``rim_q``) and updated from the shape with the held cable
quantities of the outer fixed point (its change is part of the stopping test where a notch is
closed).
"""

from __future__ import annotations

import math

from ccrobot.numerics.jit import inner

from ._rod_integrate import RB_DL, RB_EI_IN, RB_GAP, RB_H, RB_RIM, integrate_notch

#: Stop the rim-force root find when |gap| < RIM_GAP_TOL * h or the bracket is this narrow
#: relative to N (the round-off floor of the gap through the RK4 integration).
RIM_GAP_TOL = 1e-12
RIM_BRACKET_TOL = 1e-13
#: The largest rim force tried, in units of the notch's load scale (see notch_with_rims).
RIM_FORCE_BOUND = 100.0


@inner
def rim_gaps(y0, y, bp):
    """(gap on side +1, gap on side -1) [m] of a notch beam whose base state is ``y0`` and end
    state ``y`` (flat rod states, base frame; see the module docstring)."""
    dL = bp[RB_DL]
    z0 = y0[5]
    z1 = y0[8]
    z2 = y0[11]
    # distal face centre minus proximal face centre, along the proximal normal
    d0 = (y[0] - dL * y[5]) - (y0[0] + dL * z0)
    d1 = (y[1] - dL * y[8]) - (y0[1] + dL * z1)
    d2 = (y[2] - dL * y[11]) - (y0[2] + dL * z2)
    base = z0 * d0 + z1 * d1 + z2 * d2 - (bp[RB_H] - 2.0 * dL) + bp[RB_GAP]
    c = bp[RB_RIM] * (z0 * y[3] + z1 * y[6] + z2 * y[9])
    return base + c, base - c


@inner
def rim_points(y0, y, bp, q):
    """Rim points of the distal ring (q (2, 3): sides +1, -1) in the proximal face's bending
    frame, relative to the proximal face centre [m]."""
    dL = bp[RB_DL]
    r = bp[RB_RIM]
    for si in range(2):
        s = 1.0 if si == 0 else -1.0
        Q0 = y[0] - dL * y[5] + s * r * y[3] - (y0[0] + dL * y0[5])
        Q1 = y[1] - dL * y[8] + s * r * y[6] - (y0[1] + dL * y0[8])
        Q2 = y[2] - dL * y[11] + s * r * y[9] - (y0[2] + dL * y0[11])
        for a in range(3):
            q[si, a] = y0[3 + a] * Q0 + y0[6 + a] * Q1 + y0[9 + a] * Q2


@inner
def _notch_with_force(N, y, y0, n0, n1, n2, Q, i, bp, mat, kirchhoff, ext, rk):
    """Integrate beam i from its base state y0 (total cut wrench: force (n0, n1, n2), moment
    in y0) with the rim force N at the base-frame point Q; returns (kappa peak, n at the end
    (the section force), gaps (+1, -1)); y is the end state."""
    for c in range(15):
        y[c] = y0[c]
    f0 = N * y0[5]
    f1 = N * y0[8]
    f2 = N * y0[11]
    a0 = Q[0] - y0[0]
    a1 = Q[1] - y0[1]
    a2 = Q[2] - y0[2]
    y[12] += a1 * f2 - a2 * f1
    y[13] += a2 * f0 - a0 * f2
    y[14] += a0 * f1 - a1 * f0
    km, m0, m1, m2 = integrate_notch(y, n0 + f0, n1 + f1, n2 + f2, i, bp, mat, kirchhoff, ext, rk)
    gp, gm = rim_gaps(y0, y, bp)
    return km, m0, m1, m2, gp, gm


@inner
def notch_with_rims(y, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk, rim_q, Q, rims):
    """Integrate notch beam i from its base state ``y`` (updated in place to its end) under the
    total cut force (n0, n1, n2) [N] and moment (in y), with its rims as a unilateral contact
    (``rims`` False: without, the gap only measured).

    ``rim_q`` (2, 3) is the held contact point of each side (proximal face frame, see
    :func:`rim_points`); ``Q`` (3,) receives the contact point in the base frame. Returns
    (kappa peak [1/m], section force at the end (3 floats) [N], rim force N >= 0 [N], the
    smaller rim gap [m], failed): failed is True when no rim force up to
    ``RIM_FORCE_BOUND`` times the notch's load scale opens the gap (the bracket search or the
    regula falsi did not converge), and the notch is then returned without a rim force (a
    far-off Newton trial can curl a beam beyond where a rim could act; a converged solve that
    still has such a notch is reported RIM_CONTACT_FAILED)."""
    y0 = rk[6]
    for c in range(15):
        y0[c] = y[c]
    km, e0, e1, e2 = integrate_notch(y, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk)
    gp, gm = rim_gaps(y0, y, bp)
    side = 0 if gp <= gm else 1
    g0 = gp if side == 0 else gm
    if not rims or not (g0 < 0.0):  # open (or not finite: the caller reports that)
        return km, e0, e1, e2, 0.0, min(gp, gm), False
    dL = bp[RB_DL]
    for a in range(3):  # the held contact point of the closing side, in the base frame
        Q[a] = (
            y0[a]
            + dL * y0[5 + 3 * a]
            + y0[3 + 3 * a] * rim_q[side, 0]
            + y0[4 + 3 * a] * rim_q[side, 1]
            + y0[5 + 3 * a] * rim_q[side, 2]
        )
    h = bp[RB_H] - 2.0 * dL
    r = bp[RB_RIM]
    tol = RIM_GAP_TOL * bp[RB_H]
    # bracket the rim force: the gap opens as N grows (an opening moment and tension)
    n_lo = 0.0
    g_lo = g0
    # the load scale of this notch: its cut force, its cut moment over the rim radius, EI/h^2
    mom = math.sqrt(y0[12] ** 2 + y0[13] ** 2 + y0[14] ** 2)
    # first bracket: the linear beam's rim force for this gap, at most the force whose moment
    # about the rim cancels the whole cut moment (beyond it the beam would bend back, and
    # with the superelastic law's soft branch curl: the gap is monotone in N only below)
    n_hi = min(-g0 * bp[RB_EI_IN] / (r * r * max(h, dL)), mom / r)
    n_max = RIM_FORCE_BOUND * (
        math.sqrt(n0 * n0 + n1 * n1 + n2 * n2) + mom / r + bp[RB_EI_IN] / (bp[RB_H] * bp[RB_H])
    )
    g_hi = -1.0
    while n_hi <= n_max:
        km, e0, e1, e2, gp, gm = _notch_with_force(
            n_hi, y, y0, n0, n1, n2, Q, i, bp, mat, kirchhoff, ext, rk
        )
        g_hi = gp if side == 0 else gm
        if g_hi >= 0.0 or not (abs(g_hi) < 1.0):
            break
        n_lo = n_hi
        g_lo = g_hi
        n_hi *= 2.0
    if not (0.0 <= g_hi < 1.0):
        return _without_rims(y, y0, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk)
    if g_hi < tol:
        return km, e0, e1, e2, n_hi, min(gp, gm), False
    # Illinois regula falsi on g(N) = 0; the state y always belongs to the last N tried
    keep = 0
    n = n_hi
    for _ in range(100):
        n = n_hi - g_hi * (n_hi - n_lo) / (g_hi - g_lo)
        km, e0, e1, e2, gp, gm = _notch_with_force(
            n, y, y0, n0, n1, n2, Q, i, bp, mat, kirchhoff, ext, rk
        )
        g = gp if side == 0 else gm
        if not (abs(g) < 1.0):
            return _without_rims(y, y0, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk)
        if abs(g) < tol or n_hi - n_lo <= RIM_BRACKET_TOL * n_hi:
            return km, e0, e1, e2, n, min(gp, gm), False
        if g > 0.0:
            n_hi = n
            g_hi = g
            if keep == 1:
                g_lo *= 0.5
            keep = 1
        else:
            n_lo = n
            g_lo = g
            if keep == -1:
                g_hi *= 0.5
            keep = -1
    return _without_rims(y, y0, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk)


@inner
def _without_rims(y, y0, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk):
    """The notch integrated without a rim force, flagged failed (see :func:`notch_with_rims`)."""
    for c in range(15):
        y[c] = y0[c]
    km, e0, e1, e2 = integrate_notch(y, n0, n1, n2, i, bp, mat, kirchhoff, ext, rk)
    gp, gm = rim_gaps(y0, y, bp)
    return km, e0, e1, e2, 0.0, min(gp, gm), True
