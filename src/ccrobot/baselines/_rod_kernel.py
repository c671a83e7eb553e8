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

Structured arguments: ``rod`` (:class:`Rod`), ``routing`` (:class:`Routing`), ``ext`` =
(ext_ring, ext_local, ext_force, ext_xi: xi in (0, 1) puts the load on beam ext_ring at that
fraction of its notch, xi = 0 on ring ext_ring), ``opts`` = (tol, max_iter, anderson depth, Newton steps per
update of the held cable loads, outer iterations through a neighbour after which an attempt
without the rims is abandoned, 0: never; shooting passes after which an attempt is cut
back, 0: never; see :func:`iterate`), ``shape`` =
(R_ring, p_ring, x, kmax, nm_tip, rim) and ``cable`` = (P_node, u_span, L_span, T_span) of one
case; ``rim`` (N, 3) holds per beam the rim force [N], the smaller rim gap [m] and a failure
flag (:func:`shoot`).
The shooting integration is in :mod:`ccrobot.baselines._rod_shoot`.

Why it is fast: the state is a flat 15-vector, every buffer is preallocated once per solve,
and the shooting Jacobian is a forward difference computed once and then kept current by
Broyden updates, across outer iterations, load steps and (through the caller) warm solves.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ccrobot.numerics import anderson_step, solve_linear_in_place
from ccrobot.numerics.jit import copy_into, inner
from ccrobot.statics.status import (
    CONVERGED,
    DIVERGED,
    MAX_ITERATIONS,
    NON_FINITE,
    RIM_CONTACT_FAILED,
    SHOOTING_FAILED,
)

from ._rod_cables import cable_loads, held_from_shape
from ._rod_shoot import (
    N_RB,
    RB_ALPHA,
    RB_DL,
    RB_EI_IN,
    RB_GAP,
    RB_H,
    RB_RIM,
    RB_W,
    Rod,
    held_rim_points,
    shoot,
)

#: An attempt along the load path (``opts[4]`` > 0) is at a standstill, and stops there as
#: MAX_ITERATIONS, once its residual has moved by at most ``STILL_REL`` of itself on
#: ``STILL_ITER`` outer iterations in a row: traced on the ``single`` scan at 12-30 N and the
#: ``dual`` cases of tests/baselines/test_rod_rims_scan.py, a rims-on step that stalls there
#: (the held cable loads and rim points settled, the tip wrench left at 0.02-0.3 by an inner
#: Newton solve that fails the same way every time) runs on to ``ROD_STEP_MAX_ITER``, where no
#: converged step moved by less than 1e-3 of its residual on two iterations in a row.
STILL_REL = 1e-6
STILL_ITER = 2

Routing = namedtuple(
    "Routing", ["ring_ptr", "rn_a", "rn_j", "node_ring", "node_local", "n_nodes", "mu"]
)
Routing.__doc__ = (
    "Cable routing of the rod kernels: per-ring node lists (CSR ring_ptr, rn_a, "
    "rn_j), node_ring, node_local, n_nodes and the friction coefficient mu."
)

__all__ = [
    "N_RB",
    "RB_ALPHA",
    "RB_DL",
    "RB_EI_IN",
    "RB_GAP",
    "RB_H",
    "RB_RIM",
    "RB_W",
    "Rod",
    "Routing",
    "iterate",
    "shoot",
]


@inner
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


@inner
def _lu_solve(J, r, dx, A):
    """dx = -J^-1 r (6 x 6, partial pivoting); False if singular."""
    n = r.shape[0]
    for a in range(n):
        for c in range(n):
            A[a, c] = J[a, c]
        dx[a] = -r[a]
    return solve_linear_in_place(A, dx, n)


@inner
def _maxabs(v):
    s = 0.0
    for c in range(v.shape[0]):
        a = abs(v[c])
        if not (a < np.inf):
            return np.inf
        if a > s:
            s = a
    return s


@inner
def _shape_change(R_a, p_a, R_b, p_b, length_scale):
    d = 0.0
    for k in range(R_a.shape[0]):
        for a in range(3):
            for c in range(3):
                d = max(d, abs(R_a[k, a, c] - R_b[k, a, c]))
            d = max(d, abs(p_a[k, a] - p_b[k, a]) / length_scale)
    return d


@inner
def _fd_jacobian(x, r0, rod, FL, ML, ext, cab, scratch, rk, nw, jac_state):
    """Forward-difference Jacobian of the tip wrench at ``x`` (6 shooting passes) into J."""
    R_s, p_s, km_s, nm_s, rim_s = scratch
    rt, xt, J = nw[1], nw[2], nw[4]
    for c in range(6):
        copy_into(xt, x)
        h = 1e-7 * max(1.0, abs(x[c]))
        xt[c] += h
        shoot(xt, rod, FL, ML, ext, cab, R_s, p_s, km_s, nm_s, rim_s, rk, rt)
        for a in range(6):
            J[a, c] = (rt[a] - r0[a]) / h
    jac_state[0] = 1
    jac_state[1] += 1
    jac_state[2] += 6


@inner
def _newton(x, rod, FL, ML, ext, cab, trial, scratch, rk, nw, tol, max_steps, jac_state):
    """Quasi-Newton shooting on the 6 base unknowns with the ring loads (FL, ML) held in the
    ring frames. The Jacobian J is reused across steps, outer iterations and load steps and
    kept current by Broyden's rank-1 update after every accepted step; it is recomputed by
    forward differences when there is none (``jac_state[0]`` <= 0), when the last step
    contracted the tip wrench less than 4x, or when a step from the reused one fails its
    line search. ``jac_state`` = [J usable, forward-difference
    Jacobians, shooting passes]. On return (R_t, p_t) is the shape at ``x``.
    Returns (steps, |tip wrench|, ok)."""
    R_t, p_t, kmax, nm_tip, rim_t = trial
    R_s, p_s, km_s, nm_s, rim_s = scratch
    r0, rt, xt, dx, J, A = nw
    shoot(x, rod, FL, ML, ext, cab, R_t, p_t, kmax, nm_tip, rim_t, rk, r0)
    jac_state[2] += 1
    wrench = _maxabs(r0)
    if not (wrench < np.inf):
        return 0, wrench, False
    steps = 0
    prev = np.inf
    while wrench >= tol and steps < max_steps:
        steps += 1
        # a fresh Jacobian when there is none, or when the last step contracted less than
        # 4x (near a fold Broyden's secant information alone is too slow)
        fresh = jac_state[0] <= 0 or wrench > 0.25 * prev
        prev = wrench
        if fresh:
            _fd_jacobian(x, r0, rod, FL, ML, ext, cab, scratch, rk, nw, jac_state)
        accepted = False
        t = 1.0
        for _attempt in range(2):
            if not _lu_solve(J, r0, dx, A):
                if fresh:
                    jac_state[0] = 0
                    return steps, wrench, False
            else:
                t = 1.0
                for _ in range(12):
                    for c in range(6):
                        xt[c] = x[c] + t * dx[c]
                    shoot(xt, rod, FL, ML, ext, cab, R_s, p_s, km_s, nm_s, rim_s, rk, rt)
                    jac_state[2] += 1
                    wt = _maxabs(rt)
                    if wt < wrench:
                        accepted = True
                        break
                    t *= 0.5
                    if not fresh and t < 0.2:
                        break  # a stale Jacobian: recompute rather than crawl
            if accepted or fresh:
                break
            _fd_jacobian(x, r0, rod, FL, ML, ext, cab, scratch, rk, nw, jac_state)
            fresh = True
        if not accepted:
            jac_state[0] = 0
            return steps, wrench, False
        # Broyden: J += (dr - J s) s^T / (s^T s), s = t dx
        ss = 0.0
        for c in range(6):
            ss += (t * dx[c]) ** 2
        if ss > 0.0:
            for a in range(6):
                v = rt[a] - r0[a]
                for c in range(6):
                    v -= J[a, c] * t * dx[c]
                for c in range(6):
                    J[a, c] += v * t * dx[c] / ss
        copy_into(x, xt)
        copy_into(r0, rt)
        wrench = wt
        copy_into(R_t, R_s)
        copy_into(p_t, p_s)
        copy_into(kmax, km_s)
        copy_into(nm_tip, nm_s)
        copy_into(rim_t, rim_s)
    return steps, wrench, wrench < tol


@inner
def iterate(tensions, friction, ext, rod, routing, opts, shape, cable, jac, rims):
    """Outer fixed point on the held cable quantities, Anderson-accelerated as in the core,
    around an inner Newton shooting solve.

    Held between outer iterations: the span tensions and the direction of each span that
    leaves a ring toward a more distal ring (in that ring's frame); everything else about the
    cable loads is recomputed from the shape inside every shooting pass (see :func:`shoot`).
    One outer iteration: Newton-solve the rod for the held quantities h (to a tolerance tied
    to the outer residual), recompute them exactly from the new shape, g(h), and mix. Stop when
    max |g(h) - h| / (EI/h^2 of beam 1) < tol and the tip wrench is below tol. On entry
    (R_ring, p_ring) is the start shape; on return the last shape. ``rims``: the notches' rims
    as a unilateral contact (:func:`shoot`); their held contact points are updated with the
    cable quantities, by substitution, and their change (over the length scale h of beam 1)
    counts in the residual where a notch is closed. Without the rims, an attempt whose shape
    has had a notch through its neighbour by more than its open gap (gap < -h_gap) on
    ``opts[4]`` (> 0) outer iterations, not necessarily in a row, stops there as DIVERGED:
    on the load path it is a step beyond a closure that goes on to fail (see
    :data:`ccrobot.baselines._rod_batch.ROD_STEP_MAX_THROUGH`). An attempt with ``opts[4]`` > 0
    also stops, as MAX_ITERATIONS, at a standstill of its residual (:data:`STILL_REL`,
    :data:`STILL_ITER`), and one with ``opts[5]`` > 0 once it has taken more than that many
    shooting passes (:data:`ccrobot.baselines._rod_batch.ROD_RIMS_STEP_MAX_PASSES`).
    Returns (status, Newton steps, residual)."""
    ext_ring, ext_local, ext_force, ext_xi = ext
    sc, beamp, mat, kirchhoff, ring_pre = rod
    ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, mu = routing
    tol, max_iter, m_aa, inner_steps, max_through, max_passes = opts
    R_ring, p_ring, x, kmax, nm_tip, rim = shape
    P_node, u_span, L_span, T_span = cable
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
    rim_s = np.empty_like(rim)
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
    jac_state, J = jac
    A6 = np.empty((6, 6))
    rk = (y, k1, k2, k3, k4, yt, np.empty(15), np.empty(15))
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
    # int64, not the literals -1 and 0: a literal argument compiles anderson_step a second
    # time, specialised on it
    n_hist = np.int64(-1)
    head = np.int64(0)
    rim_q = np.zeros((N, 2, 3))
    rim_q_new = np.zeros((N, 2, 3))
    cab = (ring_ptr, rn_a, rn_j, node_ring, node_local, n_nodes, T_fro, w, P_sc, rim_q, rims)
    cable_loads(
        R_ring, p_ring, routing, tensions, friction, (P_node, u_span, L_span, T_span), FL, ML
    )
    _equilibrium_guess(
        R_ring, p_ring, beamp, ring_pre, FL, ML, ext_ring, ext_local, ext_force, sc, x
    )
    FL[:] = 0.0
    ML[:] = 0.0
    held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w)
    held_rim_points(R_ring, p_ring, rod, rim_q)
    copy_into(T_fro, T_span)
    best = np.inf
    res = np.inf
    total = 0
    inner_tol = 1e-3
    n_through = 0
    n_still = 0
    res_prev = -1.0
    passes_from = jac_state[2]
    for it in range(1, max_iter + 1):
        steps, wrench, ok = _newton(
            x,
            rod,
            FL,
            ML,
            ext,
            cab,
            (R_ring, p_ring, kmax, nm_tip, rim),
            (R_s, p_s, km_s, nm_s, rim_s),
            rk,
            (r0, rt, xt, dx, J, A6),
            max(0.1 * tol, inner_tol),
            inner_steps,
            jac_state,
        )
        total += steps
        if not (wrench < np.inf):
            return NON_FINITE, total, np.inf
        cable_loads(
            R_ring, p_ring, routing, tensions, friction, (P_node, u_span, L_span, T_span), FL, ML
        )
        FL[:] = 0.0
        ML[:] = 0.0
        held_from_shape(R_ring, node_ring, n_nodes, u_span, T_span, w_new)
        d = 0.0
        for v in range(nv):
            lf[v] = wf[v] / sc[0]
            gf[v] /= sc[0]
            d = max(d, abs(gf[v] - lf[v]))
        if not (d < np.inf):
            return NON_FINITE, total, np.inf
        # the held rim contact points: their change counts where a notch is closed
        held_rim_points(R_ring, p_ring, rod, rim_q_new)
        dq = 0.0
        failed = False
        for i in range(N):
            failed = failed or rim[i, 2] != 0.0
            if rim[i, 0] > 0.0:
                for si in range(2):
                    for c in range(3):
                        dq = max(dq, abs(rim_q_new[i, si, c] - rim_q[i, si, c]))
        dq *= sc[0] / sc[1]
        copy_into(rim_q, rim_q_new)
        res = max(d, wrench, dq)
        if res < tol:
            return (RIM_CONTACT_FAILED if failed else CONVERGED), total, res
        if max_through > 0 and not rims:
            for i in range(N):
                if rim[i, 1] < -beamp[i, RB_GAP]:  # a NaN gap is not through
                    n_through += 1
                    break
            if n_through >= max_through:
                return DIVERGED, total, res
        if max_through > 0:
            # at a standstill: the residual within STILL_REL of the last one on STILL_ITER
            # outer iterations in a row (an attempt along the load path only)
            n_still = n_still + 1 if abs(res - res_prev) <= STILL_REL * res_prev else 0
            if n_still >= STILL_ITER:
                return MAX_ITERATIONS, total, res
        if max_passes > 0 and jac_state[2] - passes_from > max_passes:
            return MAX_ITERATIONS, total, res
        res_prev = res
        if res > 1e6 * max(best, tol):
            return DIVERGED, total, res
        if not ok and wrench > 1e3 * max(best, tol):
            return SHOOTING_FAILED, total, res
        if it == max_iter:
            return MAX_ITERATIONS, total, res
        if m_aa > 0:
            if res > 10.0 * best:
                n_hist = np.int64(-1)
                head = np.int64(0)
            n_hist, head = anderson_step(
                lf, gf, F_hist, G_hist, f_prev, g_prev, n_hist, head, mm, l_next, Aa, rhs
            )
        else:
            copy_into(l_next, gf)
        best = min(best, res)
        inner_tol = 0.01 * max(d, dq)
        for v in range(nv):
            wf[v] = l_next[v] * sc[0]
        for a in range(nc):
            for jj in range(Jn):
                T_fro[a, jj] = T_span[a, jj] if jj < n_nodes[a] - 1 else 0.0
                if jj < n_nodes[a] - 1 and node_ring[a, jj + 1] != node_ring[a, jj]:
                    T_fro[a, jj] = math.sqrt(w[a, jj, 0] ** 2 + w[a, jj, 1] ** 2 + w[a, jj, 2] ** 2)
    return MAX_ITERATIONS, total, res
