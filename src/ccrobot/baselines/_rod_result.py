"""The :class:`~ccrobot.statics.StaticsResult` of a solved rod batch
(:func:`ccrobot.baselines.rod.solve_rod`): frames, in-plane beam states, cable outputs, base
wrench, per-case exits."""

from __future__ import annotations

import numpy as np

from ccrobot.numerics import wrench_at_frame
from ccrobot.statics import StaticsResult

from . import _rod_kernel as K


def rod_result(robot, model, rm, batch_shape, ext, shape, cable, exits, info) -> StaticsResult:
    """The StaticsResult of a solved rod batch (arrays with a leading axis B)."""
    er, el, ef = ext
    R_ring, p_ring, x, kmax, nm_tip = shape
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
        fe = np.where(on[:, None], ef[:, e], 0.0)
        F += fe
        M += np.cross(q, fe)
    W = np.concatenate([F, M], axis=-1)
    wrench = np.empty((B, 6))
    for b in range(B):  # in the F/T sensor frame, about its origin (as the core kernel does)
        wrench_at_frame(W[b], model.T_base_sensor, wrench[b])
    peak = kmax * rm.beamp[:, K.RB_W] / 2.0
    bs = batch_shape
    info = dict(info)
    info["base_unknowns"] = (x * np.repeat(rm.scale, 3)).reshape(*bs, 6)
    return StaticsResult(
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
        status=codes[:, 0].reshape(bs),
        iterations=codes[:, 1].reshape(bs),
        residual=resid.reshape(bs),
        load_fraction=fraction.reshape(bs),
        info=info,
    )

