"""Capstan friction with memory: Coulomb friction at every cable node, given the previous
tensions (docs/model.md section 2).

The paper's law sets every span of a cable to one edge of its friction cone at once:
T0 exp(-mu S_j) while the cable is pulled in (loading), T0 exp(+mu S_j) while it is paid
out (unloading). A real cable sticks: at a node of deflection angle dphi the tensions on its
two sides may differ by any factor in [e^{-mu dphi}, e^{+mu dphi}] (the Euler-Eytelwein
cone), and a span keeps its previous tension while that tension lies inside the cone of its
proximal neighbour; only when it leaves the cone does it slip, to the nearer edge.
"""

from __future__ import annotations

import math

from numba import njit

# A span that lies on its cone edge to within this relative band sticks (keeps its tension):
# a profile that slipped last time sits on the edge up to rounding, and the band keeps the
# rounding from counting it as a new slip. 1e-12 is far below any physical tension change.
_EDGE_RTOL = 1e-12
_EDGE_LO = 1.0 - _EDGE_RTOL
_EDGE_HI = 1.0 + _EDGE_RTOL


@njit(cache=True, error_model="numpy")
def spans_with_memory(T0, dphi, T_prev, mu, T_out):
    """Span tensions of one cable under Coulomb (capstan) friction with memory.

    Parameters
    ----------
    T0 : float
        Drive tension at the base entry, proximal of node 0 [N].
    dphi : ndarray, shape (nn,)
        Deflection angle at node j along the cable [rad]: node j is the node proximal to
        span j, j = 0 the base entry (between the drive and span 0), j = nn - 1 the last
        interior node.
    T_prev : ndarray, shape (nn,)
        Previous tension of span j [N]; NaN means no memory for that span: it takes the cone
        edge on the side the nearest proximal slipping span took (the direction of the
        change), the lower (loading) edge when no span proximal to it slipped.
    mu : float
        Friction coefficient.
    T_out : ndarray, shape (nn,)
        Written: the new tension of span j [N].

    Returns
    -------
    int
        Number of spans that slipped (0: the whole cable stuck).

    Notes
    -----
    Proximal to distal, with T_{-1} = T0: span j keeps T_prev[j] if it lies inside
    [T_{j-1} e^{-mu dphi_j}, T_{j-1} e^{+mu dphi_j}] (widened by 1e-12 relative, so that a
    span left on an edge by the last slip is not counted as slipping again by rounding), else
    it goes to the nearer edge. With
    T_prev below every lower edge this is the paper's loading law T0 exp(-mu S_j), with
    T_prev above every upper edge its unloading law T0 exp(+mu S_j), S_j = sum of dphi_0..j.
    """
    slipped = 0
    direction = -1.0  # the edge a span without memory takes: -1 lower (loading), +1 upper
    run = 0.0  # edge of the current run of slipping spans (0: none, the last span stuck)
    T = T0
    T_ref = T0  # tension where the current run started
    A = 0.0  # deflection accumulated since T_ref, summed in the order cable_spans sums S_j
    for j in range(dphi.shape[0]):
        lo = T * math.exp(-mu * dphi[j]) * _EDGE_LO
        hi = T * math.exp(mu * dphi[j]) * _EDGE_HI
        tp = T_prev[j]
        if tp != tp:  # NaN: no memory
            edge = direction
        elif tp < lo:
            edge = -1.0
        elif tp > hi:
            edge = 1.0
        else:
            edge = 0.0
        if edge == 0.0:
            T = tp
            run = 0.0
        else:
            slipped += 1
            direction = edge
            if edge != run:  # a new run of slipping spans starts at span j
                T_ref = T
                A = 0.0
                run = edge
            # a run along one edge is T_ref exp(+-mu A), A summed like S_j in cable_spans, so
            # the extremes reproduce the paper's laws to the last bit
            A += dphi[j]
            T = T_ref * math.exp(edge * mu * A)
        T_out[j] = T
    return slipped
