"""The cable-span kernel: cable nodes in the base frame, span directions and lengths,
accumulated deflection angles and capstan tensions (Algorithm 1, lines 4-6; paper Eq. delta
with atan2 for accuracy near zero; Eq. T_trans as corrected by model.md section 2).

A cable is a polyline of nodes, each fixed in one ring frame (``ccrobot.statics.model``
builds the routing); span j runs from node j to node j + 1 and carries T0 exp(-/+ mu S_j),
S_j the deflection accumulated proximal to span j, the base entry included.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the core kernel's floating-point flags (see ccrobot.statics._kernel)
_FAST = {"nsz", "arcp", "contract", "reassoc"}


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def cable_spans(R_ring, p_ring, node_ring, node_local, n_nodes, tensions, unloading, mu, P_node,
                u_span, L_span, T_span, S_span, all_tensions):
    """Cable nodes in the base frame, span directions and lengths, accumulated deflection
    angles and capstan tensions at the ring frames (R_ring, p_ring) (Algorithm 1, lines 4-6).

    Deflection at a node: atan2(|v x d|, v . d), the base entry with the cable arriving along
    +z; span j carries T0 exp(-/+ mu S_j). ``T_span`` is written for the spans between rings
    (those that cross a beam cut), or for every span when ``all_tensions``; ``S_span`` always.
    """
    sgn = 1.0 if unloading else -1.0
    for a in range(node_ring.shape[0]):
        nn = n_nodes[a]
        k = node_ring[a, 0]
        for c in range(3):
            P_node[a, 0, c] = (p_ring[k, c] + R_ring[k, c, 0] * node_local[a, 0, 0]
                               + R_ring[k, c, 1] * node_local[a, 0, 1]
                               + R_ring[k, c, 2] * node_local[a, 0, 2])
        S = 0.0
        v0 = 0.0
        v1 = 0.0
        v2 = 1.0  # the cable arrives axially at the base entry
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
            # deflection angle at node j: atan2(|v x d|, v . d)
            c0 = v1 * d2 - v2 * d1
            c1 = v2 * d0 - v0 * d2
            c2 = v0 * d1 - v1 * d0
            S += math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), v0 * d0 + v1 * d1 + v2 * d2)
            u_span[a, j, 0] = d0
            u_span[a, j, 1] = d1
            u_span[a, j, 2] = d2
            L_span[a, j] = ln
            S_span[a, j] = S
            # only spans between rings cross a beam cut: the others' tensions are output only
            # (filled in by _outputs)
            if all_tensions or k1 != k:
                T_span[a, j] = tensions[a] * math.exp(sgn * mu * S)
            else:
                T_span[a, j] = np.nan
            v0 = d0
            v1 = d1
            v2 = d2
