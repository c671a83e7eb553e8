"""Cable loads of the Cosserat rod kernels (:mod:`ccrobot.baselines._rod_kernel`): the
core's routing and capstan friction (with or without memory) evaluated on the rod's shape,
summed per ring, and the held outgoing span forces of the outer fixed point."""

from __future__ import annotations

from ccrobot.cables import cable_spans, spans_with_memory
from ccrobot.numerics.jit import inner


@inner
def cable_loads(R_ring, p_ring, routing, tensions, friction, cable, FL, ML):
    """Cable nodes, spans and capstan tensions at the shape (R_ring, p_ring), and the resulting
    node forces T_j u_j - T_{j-1} u_{j-1} summed per ring in the ring frame (FL) with their
    moments about the ring origin (ML). The routing and friction are the core's
    (:func:`ccrobot.cables.cable_spans`; with memory :func:`ccrobot.cables.spans_with_memory`).
    ``friction`` = (unloading, memory, T_prev (nc, J), S (nc, J) scratch, dphi (J,) scratch,
    T_out (J,) scratch): with ``memory`` the span tensions follow the friction law with memory
    from the previous span tensions T_prev (NaN: none), else the paper's law."""
    node_ring, node_local, n_nodes, mu = (
        routing.node_ring,
        routing.node_local,
        routing.n_nodes,
        routing.mu,
    )
    unloading, memory, T_prev, S_span, dphi, T_out = friction
    P_node, u_span, L_span, T_span = cable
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
        S_span,
        True,
    )
    if memory:
        for a in range(node_ring.shape[0]):
            ns = n_nodes[a] - 1
            prev_S = 0.0
            for j in range(ns):
                dphi[j] = S_span[a, j] - prev_S
                prev_S = S_span[a, j]
            spans_with_memory(tensions[a], dphi[:ns], T_prev[a, :ns], mu, T_out[:ns])
            for j in range(ns):
                T_span[a, j] = T_out[j]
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


@inner
def held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w):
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
