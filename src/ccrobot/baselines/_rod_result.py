"""The :class:`~ccrobot.statics.StaticsResult` of a solved rod batch
(:func:`ccrobot.baselines.rod.solve_rod`): frames, in-plane beam states, cable outputs, base
wrench, per-case exits."""

from __future__ import annotations

import dataclasses

import numpy as np

from ccrobot.numerics import wrench_at_frame
from ccrobot.statics import StaticsResult

from . import _rod_kernel as K

_RESULT_FIELDS = {f.name for f in dataclasses.fields(StaticsResult)}


def entry_directions(robot) -> np.ndarray:
    """d_a (8, 3) [-], base frame: the core's ``ccrobot.statics.cable_entry_directions``
    (the direction each cable leaves its base entry toward its drive; axial, -z)."""
    try:
        from ccrobot.statics import cable_entry_directions
    except ImportError:  # before statics v2: the cables arrive axially
        d = np.zeros((8, 3))
        d[:, 2] = -1.0
        return d
    return np.asarray(cable_entry_directions(robot), dtype=float)


def sensed_wrench(robot, model, rm, tensions, x, cable, base_wrench) -> np.ndarray:
    """(B, 6) what the F/T sensor reads, in its frame about its origin [N, N m].

    With the sensor carrying the robot and the cable entry guides (the robot file's
    ``ft_sensor_carries = "robot_and_guides"``, the default): the rod's internal wrench at
    the base of beam 1 (the shooting solution, so that the identity below is an equilibrium
    check to solver tolerance, not an algebraic one) plus every cable node force on ring 0,
    the base entry's being T_0 u_0 + T_a d_a (span 0 pulling distally, the drive side along
    d_a). Then F_s = sum_a T_a d_a + the external loads. With ``"robot"`` the sensor sits
    distal of the guides and reads ``base_wrench``.
    """
    if getattr(robot, "ft_sensor_carries", "robot_and_guides") == "robot":
        return base_wrench.copy()
    P_node, u_span, T_span = cable
    B = x.shape[0]
    d = entry_directions(robot)
    n0 = x[:, :3] * rm.scale[0]
    m0 = x[:, 3:] * rm.scale[1]
    pre = model.ring_pre[0]
    bpt = pre[:3, 3] - rm.beamp[0, K.RB_DL] * pre[:3, 2]  # base point of beam 1 (base frame)
    F = n0.copy()
    M = m0 + np.cross(bpt, n0)
    for a in range(model.node_ring.shape[0]):
        for j in range(int(model.n_nodes[a])):
            if model.node_ring[a, j] != 0:
                continue
            f = np.zeros((B, 3))
            if j < model.n_nodes[a] - 1:
                f += T_span[:, a, j, None] * u_span[:, a, j]
            if j > 0:
                f -= T_span[:, a, j - 1, None] * u_span[:, a, j - 1]
            else:
                f += tensions[:, a, None] * d[a]
            F += f
            M += np.cross(P_node[:, a, j], f)
    W = np.concatenate([F, M], axis=-1)
    out = np.empty((B, 6))
    for b in range(B):
        wrench_at_frame(W[b], model.T_base_sensor, out[b])
    return out


def rod_result(
    robot, model, rm, batch_shape, tensions, ext, shape, cable, exits, info
) -> StaticsResult:
    """The StaticsResult of a solved rod batch (arrays with a leading axis B; ``tensions``
    (B, 8) the drive tensions [N])."""
    er, el, ef, ex = ext
    R_ring, p_ring, x, kmax, nm_tip, rim = shape
    P_node, u_span, L_span, T_span = cable
    codes, resid, fraction = exits
    B = er.shape[0]
    n = model.n_beams
    nc, J = model.node_ring.shape
    T_ring = np.zeros((B, n + 1, 4, 4))
    T_ring[:, :, :3, :3] = R_ring
    T_ring[:, :, :3, 3] = p_ring
    T_ring[:, :, 3, 3] = 1.0
    T_bb = T_ring[:, :n] @ model.ring_pre[:n]
    tip = T_ring[:, n] @ model.ring_pre[n]
    alpha = rm.beamp[:, K.RB_ALPHA]
    dL = rm.beamp[:, K.RB_DL]
    ca, sa = np.cos(alpha)[:, None], np.sin(alpha)[:, None]
    Rb = T_bb[:, :, :3, :3]
    bx = Rb[..., 0] * ca + Rb[..., 1] * sa
    by = -Rb[..., 0] * sa + Rb[..., 1] * ca
    bz = Rb[..., 2]
    pB = T_bb[:, :, :3, 3] - dL[:, None] * bz
    e3 = R_ring[:, 1:, :, 2]
    pE = p_ring[:, 1:] + dL[:, None] * e3
    d = pE - pB
    state = np.stack(
        [
            np.sum(d * bx, -1),
            np.sum(d * bz, -1),
            np.arctan2(np.sum(e3 * bx, -1), np.sum(e3 * bz, -1)),
        ],
        axis=-1,
    )
    nt, mt = nm_tip[..., :3], nm_tip[..., 3:]
    beam_loads = np.stack([np.sum(nt * bx, -1), np.sum(nt * bz, -1), np.sum(mt * by, -1)], -1)
    valid = np.arange(J)[None, :] < model.n_nodes[:, None]  # (nc, J)
    cable_points = np.where(valid[None, :, :, None], P_node, np.nan)
    span_valid = np.arange(J - 1)[None, :] < (model.n_nodes[:, None] - 1)
    span_tensions = np.where(span_valid[None], T_span[:, :, : J - 1], np.nan)
    lengths = np.sum(np.where(span_valid[None], L_span[:, :, : J - 1], 0.0), axis=-1)
    # base wrench: span 0 of every cable pulls back along itself, plus the external loads
    f0 = -T_span[:, :, 0, None] * u_span[:, :, 0]
    F = f0.sum(axis=1)
    M = np.cross(P_node[:, :, 0], f0).sum(axis=1)
    for e in range(er.shape[1]):
        k = er[:, e]
        on = k >= 0
        if not np.any(on):
            continue
        kk = np.where(on, k, 0)
        Rk = R_ring[np.arange(B), kk]
        q = p_ring[np.arange(B), kk] + np.einsum("bij,bj->bi", Rk, el[:, e])
        xi = ex[:, e]
        beam = on & (xi > 0.0) & (xi < 1.0)
        if np.any(beam):  # on a notch beam: between its faces, offset in the bending frame
            kb = np.minimum(kk, n - 1)
            b = np.arange(B)
            base = T_bb[b, kb]
            a = rm.beamp[kb, K.RB_ALPHA]
            ca, sa = np.cos(a), np.sin(a)
            rz = np.zeros((B, 3, 3))
            rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = ca, -sa, sa, ca, 1
            near = np.where((xi < 0.5)[:, None, None], base[:, :3, :3], R_ring[b, kb + 1]) @ rz
            p0, p1 = base[:, :3, 3], p_ring[b, kb + 1]
            qb = p0 + (p1 - p0) * xi[:, None] + np.einsum("bij,bj->bi", near, el[:, e])
            q = np.where(beam[:, None], qb, q)
        fe = np.where(on[:, None], ef[:, e], 0.0)
        F += fe
        M += np.cross(q, fe)
    W = np.concatenate([F, M], axis=-1)
    wrench = np.empty((B, 6))
    for b in range(B):  # in the F/T sensor frame, about its origin (as the core kernel does)
        wrench_at_frame(W[b], model.T_base_sensor, wrench[b])
    sensed = sensed_wrench(robot, model, rm, tensions, x, (P_node, u_span, T_span), wrench)
    peak = kmax * rm.beamp[:, K.RB_W] / 2.0
    bs = batch_shape
    info = dict(info)
    info["base_unknowns"] = (x * np.repeat(rm.scale, 3)).reshape(*bs, 6)
    extra = {}
    if "sensed_wrench" in _RESULT_FIELDS:
        extra["sensed_wrench"] = sensed.reshape(*bs, 6)
    else:  # a StaticsResult without the field (before statics v2): reported in info
        info["sensed_wrench"] = sensed.reshape(*bs, 6)
    return StaticsResult(
        **extra,
        state=state.reshape(*bs, n, 3),
        T_base_beam_base=T_bb.reshape(*bs, n, 4, 4),
        T_base_beam_tip=T_ring[:, 1:].reshape(*bs, n, 4, 4),
        tip_pose=tip.reshape(*bs, 4, 4),
        cable_points=cable_points.reshape(*bs, nc, J, 3),
        span_tensions=span_tensions.reshape(*bs, nc, J - 1),
        cable_lengths=lengths.reshape(*bs, nc),
        cable_length_change=(lengths - model.straight_lengths).reshape(*bs, nc),
        base_wrench=wrench.reshape(*bs, 6),
        peak_strain=peak.reshape(*bs, n),
        beam_loads=beam_loads.reshape(*bs, n, 3),
        ring_gap=rim[..., 1].reshape(*bs, n),
        rim_force=rim[..., 0].reshape(*bs, n),
        status=codes[:, 0].reshape(bs),
        iterations=codes[:, 1].reshape(bs),
        residual=resid.reshape(bs),
        load_fraction=fraction.reshape(bs),
        info=info,
    )
