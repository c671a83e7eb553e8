"""Every output of one load case of the compiled solver, from the quantities of the last map
evaluation (:mod:`ccrobot.statics._kernel`): frames, tip pose, cables, peak strains, the base
wrench and the sensed F/T wrench (docs/model.md section 7), the rim gaps and rim forces."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.beams.material import curvature_from_moment
from ccrobot.numerics import add_point_force, wrench_at_frame
from ccrobot.numerics.jit import inner
from ccrobot.statics._contact import rim_gap_from_cos_sin


@inner
def outputs(x, loads_in, model, work, out):
    """Every output of one load case at state ``x`` from the map quantities in ``work``."""
    tensions = loads_in.tensions
    ext_ring = loads_in.ext_ring
    ext_force = loads_in.ext_force
    beam = model.beam
    material = model.material
    mu = model.mu
    node_ring = model.node_ring
    R_ring, p_ring, R_b, p_b = work.R_ring, work.p_ring, work.R_b, work.p_b
    loads = work.loads
    n = beam.shape[0]
    sgn = 1.0 if loads_in.unloading else -1.0
    for i in range(n):
        for c in range(3):
            out.state[i, c] = x[i, c]
            out.beam_loads[i, c] = loads[i, c]
            for d in range(3):
                out.T_beam_base[i, c, d] = R_b[i, c, d]
                out.T_beam_tip[i, c, d] = R_ring[i + 1, c, d]
            out.T_beam_base[i, c, 3] = p_b[i, c]
            out.T_beam_tip[i, c, 3] = p_ring[i + 1, c]
        for c in range(3):
            out.T_beam_base[i, 3, c] = 0.0
            out.T_beam_tip[i, 3, c] = 0.0
        out.T_beam_base[i, 3, 3] = 1.0
        out.T_beam_tip[i, 3, 3] = 1.0
        # peak bending moment: at the tip (M) or the effective root (M + z F_r - r F_z, plus
        # the moment of a contact on the beam itself), less what the rims of a closed notch
        # carry (not the beam's section)
        m_peak = max(abs(work.tip_moment[i]), abs(work.root_moment[i]))
        kappa = curvature_from_moment(m_peak, material[1], material[2], material[3],
                                      beam[i, 3], beam[i, 2], int(material[0]), 0.0)
        out.peak_strain[i] = kappa * beam[i, 2] / 2.0
        out.rim_force[i] = work.rim_force[i]
        # the smaller of the two rim gaps: on the side the beam bends toward (with cos and sin
        # of theta from the map's frame chain at this state: no libm call)
        out.ring_gap[i] = rim_gap_from_cos_sin(x[i, 1], work.cs_theta[i, 0], work.cs_theta[i, 1],
                                               1.0 if x[i, 2] >= 0.0 else -1.0, beam[i])
    # tip frame: last ring * its cap
    for c in range(3):
        for d in range(4):
            s = 0.0
            for e in range(3):
                s += R_ring[n, c, e] * model.ring_pre[n, e, d]
            if d == 3:
                s += p_ring[n, c]
            out.tip_pose[c, d] = s
    out.tip_pose[3, 0] = 0.0
    out.tip_pose[3, 1] = 0.0
    out.tip_pose[3, 2] = 0.0
    out.tip_pose[3, 3] = 1.0
    # cables; and the base wrench = what the robot exerts on its base plane (cut just distal
    # of the base entries): span 0 of every cable pulls back along itself, plus external loads
    P_node, u_span, L_span, S_span = work.P_node, work.u_span, work.L_span, work.S_span
    W = np.zeros(6)
    for a in range(node_ring.shape[0]):
        nn = model.n_nodes[a]
        total = 0.0
        for j in range(node_ring.shape[1]):
            for c in range(3):
                out.cable_points[a, j, c] = P_node[a, j, c] if j < nn else np.nan
            if j < out.span_tensions.shape[1]:
                # the map's own tension (NaN for a span inside a ring without memory)
                out.span_tensions[a, j] = work.T_span[a, j] if j < nn - 1 else np.nan
            if j < nn - 1:
                total += L_span[a, j]
        if not loads_in.memory:
            # inside a ring: the map leaves it out, the same formula (a loop of its own: a
            # libm call among the stores above spilled their registers at every span)
            for j in range(nn - 1):
                if node_ring[a, j + 1] == node_ring[a, j]:
                    out.span_tensions[a, j] = tensions[a] * math.exp(sgn * mu * S_span[a, j])
        out.cable_lengths[a, 0] = total
        out.cable_lengths[a, 1] = total - model.straight_lengths[a]
        t = out.span_tensions[a, 0]
        add_point_force(W, P_node[a, 0, 0], P_node[a, 0, 1], P_node[a, 0, 2],
                        -t * u_span[a, 0, 0], -t * u_span[a, 0, 1], -t * u_span[a, 0, 2])
    for e in range(ext_ring.shape[0]):
        if ext_ring[e] < 0:
            continue
        q = work.q_ext
        add_point_force(W, q[e, 0], q[e, 1], q[e, 2], ext_force[e, 0], ext_force[e, 1],
                        ext_force[e, 2])
    # expressed at the F/T sensor frame, about its origin
    wrench_at_frame(W, model.T_base_sensor, out.base_wrench)
    # the sensed wrench: a sensor proximal of the entry guides carries, besides the robot's
    # base wrench, each guide's load from its cable: span 0 pulling distally along u_0 and
    # the drive side pulling along d_a with the drive tension T_a (docs/model.md section 7)
    if model.ft_mode[0] != 0.0:
        for a in range(node_ring.shape[0]):
            t = out.span_tensions[a, 0]
            d = model.entry_directions
            add_point_force(W, P_node[a, 0, 0], P_node[a, 0, 1], P_node[a, 0, 2],
                            t * u_span[a, 0, 0] + tensions[a] * d[a, 0],
                            t * u_span[a, 0, 1] + tensions[a] * d[a, 1],
                            t * u_span[a, 0, 2] + tensions[a] * d[a, 2])
    wrench_at_frame(W, model.T_base_sensor, out.sensed_wrench)
