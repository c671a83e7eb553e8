"""The cable-span kernel: cable nodes in the base frame, span directions and lengths,
accumulated deflection angles and capstan tensions (Algorithm 1, lines 4-6; paper Eq. delta
in its atan2 form for accuracy near zero, evaluated by :func:`angle_from_sin_cos`; Eq. T_trans
as corrected by model.md section 2).

A cable is a polyline of nodes, each fixed in one ring frame (``ccrobot.statics.model``
builds the routing); span j runs from node j to node j + 1 and carries T0 exp(-/+ mu S_j),
S_j the deflection accumulated proximal to span j, the base entry included.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the core kernel's floating-point flags (see ccrobot.statics._kernel)
_FAST = {"nsz"}

# Cephes atan rational (S. L. Moshier, atan.c): atan(t) = t + t z P(z) / Q(z), z = t^2, peak
# relative error 1.8e-16 on 0 <= t <= 0.66 (Q monic, its leading 1 left out).
_P0, _P1, _P2, _P3, _P4 = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
                           -7.500855792314704667340e1, -1.228866684490136173410e2,
                           -6.485021904942025371773e1)
_Q0, _Q1, _Q2, _Q3, _Q4 = (2.485846490142306297962e1, 1.650270098316988542046e2,
                           4.328810604912902668951e2, 4.853903996359136964868e2,
                           1.945506571482613964425e2)
#: tan(theta / 2) up to which the rational is used: theta <= 2 atan(0.66) = 1.167 rad
HALF_ANGLE_TAN_MAX = 0.66


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def _half_angle_rational(s, c):
    """(2 atan(s / (1 + c)) by Cephes' rational, whether it applies: 1 + c > 0 and
    s / (1 + c) <= ``HALF_ANGLE_TAN_MAX``, false for NaN); the value is meaningless where it
    does not. No libm call: a loop of these runs without spilling registers."""
    d = 1.0 + c
    t = s / d
    z = t * t
    p = (((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4
    q = ((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4
    return 2.0 * (t + t * (z * p / q)), d > 0.0 and s <= HALF_ANGLE_TAN_MAX * d


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def _sin_cos_between(v0, v1, v2, d0, d1, d2):
    """(|v x d|, v . d) of two directions: the deflection's sine and cosine for unit ones."""
    c0 = v1 * d2 - v2 * d1
    c1 = v2 * d0 - v0 * d2
    c2 = v0 * d1 - v1 * d0
    return math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), v0 * d0 + v1 * d1 + v2 * d2


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def _deflection_by_atan2(u_span, a, j):
    """atan2(|v x d|, v . d) at node j of cable a, d = ``u_span[a, j]``, v the direction
    proximal to it (+z at the base entry): where the rational does not apply."""
    v0 = 0.0
    v1 = 0.0
    v2 = 1.0
    if j > 0:
        v0 = u_span[a, j - 1, 0]
        v1 = u_span[a, j - 1, 1]
        v2 = u_span[a, j - 1, 2]
    s, c = _sin_cos_between(v0, v1, v2, u_span[a, j, 0], u_span[a, j, 1], u_span[a, j, 2])
    return math.atan2(s, c)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def angle_from_sin_cos(s, c):
    """The angle theta in [0, pi] [rad] with sin theta = ``s`` >= 0 and cos theta = ``c``
    (up to a common positive factor): atan2(s, c), for the cable kernel.

    By the half angle, t = tan(theta / 2) = s / (1 + c), and theta = 2 atan(t) with Cephes'
    rational atan for t <= 0.66 (theta <= 1.167 rad, every deflection of the working range);
    beyond, and for non-finite input, ``math.atan2``. Near parallel spans t ~ s / 2 keeps
    full relative accuracy (no 1 - c cancellation); the tests bound the difference from
    ``math.atan2`` by 2.3e-16 rad absolute and 3.5e-16 relative over 0 .. pi, down to
    1e-300 rad and on near-parallel unit vectors. Cheaper than libm's atan2, which was 28 %
    of an iteration of the static kernel (no argument reduction, one division).

    Examples
    --------
    >>> import math
    >>> abs(angle_from_sin_cos(math.sin(0.3), math.cos(0.3)) - 0.3) < 1e-16
    True
    """
    r, ok = _half_angle_rational(s, c)
    if ok:
        return r
    return math.atan2(s, c)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def cable_spans(R_ring, p_ring, node_ring, node_local, n_nodes, tensions, unloading, mu, P_node,
                u_span, L_span, T_span, S_span, all_tensions):
    """Cable nodes in the base frame, span directions and lengths, accumulated deflection
    angles and capstan tensions at the ring frames (R_ring, p_ring) (Algorithm 1, lines 4-6).

    Deflection at a node: atan2(|v x d|, v . d) (:func:`angle_from_sin_cos`), the base entry
    with the cable arriving along +z; span j carries T0 exp(-/+ mu S_j). ``T_span`` is written
    for the spans between rings (those that cross a beam cut), or for every span when
    ``all_tensions``; ``S_span`` always.

    Why it is fast: each cable is done in loops of one kind of work each (nodes, directions
    and lengths; the deflections' sines and cosines; the rational half-angle atan; the
    running sum S_j; the tensions). A libm call (``math.exp``, ``math.atan2``) clobbers
    every floating-point register, so in one loop over the spans it sent every quantity in
    flight to memory and back at each span; apart, the exponentials run back to back and
    the rational's loop, free of calls, is vectorised. The same operations in the same order
    as one loop: bit-identical results, in 40 % less time (``tests/cables/test_spans.py``
    checks them against a one-loop reference).
    """
    sgn = 1.0 if unloading else -1.0
    for a in range(node_ring.shape[0]):
        nn = n_nodes[a]
        k = node_ring[a, 0]
        for c in range(3):
            P_node[a, 0, c] = (p_ring[k, c] + R_ring[k, c, 0] * node_local[a, 0, 0]
                               + R_ring[k, c, 1] * node_local[a, 0, 1]
                               + R_ring[k, c, 2] * node_local[a, 0, 2])
        for j in range(nn - 1):
            k = node_ring[a, j]
            k1 = node_ring[a, j + 1]
            if k1 == k:
                # a span inside one ring (a channel, or the entry into ring 0) runs along the
                # ring's axis (model_arrays_from_robot checks this): no transform, no sqrt
                ln = node_local[a, j + 1, 2] - node_local[a, j, 2]
                d0 = R_ring[k, 0, 2]
                d1 = R_ring[k, 1, 2]
                d2 = R_ring[k, 2, 2]
                P_node[a, j + 1, 0] = P_node[a, j, 0] + ln * d0
                P_node[a, j + 1, 1] = P_node[a, j, 1] + ln * d1
                P_node[a, j + 1, 2] = P_node[a, j, 2] + ln * d2
            else:
                for c in range(3):
                    P_node[a, j + 1, c] = (p_ring[k1, c]
                                           + R_ring[k1, c, 0] * node_local[a, j + 1, 0]
                                           + R_ring[k1, c, 1] * node_local[a, j + 1, 1]
                                           + R_ring[k1, c, 2] * node_local[a, j + 1, 2])
                d0 = P_node[a, j + 1, 0] - P_node[a, j, 0]
                d1 = P_node[a, j + 1, 1] - P_node[a, j, 1]
                d2 = P_node[a, j + 1, 2] - P_node[a, j, 2]
                ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                d0 /= ln
                d1 /= ln
                d2 /= ln
            u_span[a, j, 0] = d0
            u_span[a, j, 1] = d1
            u_span[a, j, 2] = d2
            L_span[a, j] = ln
        # deflection angle at node j: atan2(|v x d|, v . d) (angle_from_sin_cos), v the
        # direction proximal to it; in three loops: the sines and cosines (into this cable's
        # rows of T_span and S_span, scratch until the last pass), the rational where it
        # applies (NaN where not), and the running sum with atan2 where the rational did
        # not apply (beyond 1.167 rad, or NaN)
        s_row = T_span[a]
        c_row = S_span[a]
        v0 = 0.0
        v1 = 0.0
        v2 = 1.0  # the cable arrives axially at the base entry
        for j in range(nn - 1):
            d0 = u_span[a, j, 0]
            d1 = u_span[a, j, 1]
            d2 = u_span[a, j, 2]
            s_row[j], c_row[j] = _sin_cos_between(v0, v1, v2, d0, d1, d2)
            v0 = d0
            v1 = d1
            v2 = d2
        for j in range(nn - 1):
            r, ok = _half_angle_rational(s_row[j], c_row[j])
            c_row[j] = r if ok else np.nan
        S = 0.0
        for j in range(nn - 1):
            phi = c_row[j]
            if phi != phi:
                phi = _deflection_by_atan2(u_span, a, j)
            S += phi
            S_span[a, j] = S
        # only spans between rings cross a beam cut: the others' tensions are output only
        # (filled in by _outputs)
        t0 = tensions[a]
        for j in range(nn - 1):
            if all_tensions or node_ring[a, j + 1] != node_ring[a, j]:
                T_span[a, j] = t0 * math.exp(sgn * mu * S_span[a, j])
            else:
                T_span[a, j] = np.nan
