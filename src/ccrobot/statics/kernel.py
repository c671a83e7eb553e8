"""Compiled group-parallel solver of the static model (Algorithm 1 of the paper).

One iteration of the fixed-point map ``x -> g(x)`` (``_iteration_map``) does, for a state
x = (r_i, z_i, theta_i) of every beam:

1. chain: ring and beam frames by the product of exponentials (paper Eq. Ts1_1, model.md 1);
2. cable nodes in their ring frames, span directions and deflection angles (Eq. delta, with
   atan2 for accuracy near zero);
3. capstan friction: T_j = T0 exp(-/+ mu S_j), S_j the deflection accumulated proximal to
   span j, base entry included (Eq. T_trans as corrected by model.md 2);
4. cut-section loads at every beam tip (distal free body): each cable span crossing the cut
   pulls back along itself, external loads act on the beams proximal to their ring;
5. loads into each beam's base frame, the material's secant stiffness, and **all beams solved
   at once** by the TBCM (the paper's N x 3 "group-parallel" step).

The fixed point is accelerated by Anderson mixing (type II, depth ``m``, restarted when the
residual grows), which removes the period-2 oscillation of the plain iteration at large
deflection (model.md 4). Status codes: see :data:`STATUS_NAMES`.

Why it is fast: every array is preallocated per element, transforms are stored as 3x3
rotations plus positions (no 4x4 products), and each batch element is independent, so a batch
is spread over the cores with ``prange``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ccrobot.beams.material import curvature_from_moment, secant_stiffness
from ccrobot.beams.tbcm import beam_response

CONVERGED = 0
MAX_ITERATIONS = 1
NON_FINITE = 2
DIVERGED = 3
STATUS_NAMES = {
    CONVERGED: "converged",
    MAX_ITERATIONS: "max_iterations",
    NON_FINITE: "non_finite",
    DIVERGED: "diverged",
}

# Floating-point contraction and reassociation let LLVM fuse and vectorise the small dense
# loops; NaN/inf semantics and exact libm functions are kept (the status tests rely on them).
_FAST = {"nsz", "arcp", "contract", "reassoc"}

# map return codes
_MAP_OK = 0
_MAP_BUCKLED = 1


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _chain(x, beam, ring_pre, R_ring, p_ring, R_b, p_b, R_B, P_tip):
    """Ring frames (R_ring, p_ring), beam base faces (R_b, p_b), bending frames R_B and the
    beam tip load points P_tip for state ``x`` (N, 3)."""
    n = x.shape[0]
    for a in range(3):
        for c in range(3):
            R_ring[0, a, c] = 1.0 if a == c else 0.0
        p_ring[0, a] = 0.0
    for i in range(n):
        # T_b = T_ring[i] @ ring_pre[i]
        for a in range(3):
            for c in range(3):
                R_b[i, a, c] = (R_ring[i, a, 0] * ring_pre[i, 0, c]
                                + R_ring[i, a, 1] * ring_pre[i, 1, c]
                                + R_ring[i, a, 2] * ring_pre[i, 2, c])
            p_b[i, a] = (p_ring[i, a] + R_ring[i, a, 0] * ring_pre[i, 0, 3]
                         + R_ring[i, a, 1] * ring_pre[i, 1, 3] + R_ring[i, a, 2] * ring_pre[i, 2, 3])
        ca = math.cos(beam[i, 0])
        sa = math.sin(beam[i, 0])
        dL = beam[i, 4]
        r = x[i, 0]
        z = x[i, 1]
        th = x[i, 2]
        ct = math.cos(th)
        st = math.sin(th)
        for a in range(3):
            # bending frame R_B = R_b rz(alpha)
            bx = R_b[i, a, 0] * ca + R_b[i, a, 1] * sa
            by = -R_b[i, a, 0] * sa + R_b[i, a, 1] * ca
            bz = R_b[i, a, 2]
            R_B[i, a, 0] = bx
            R_B[i, a, 1] = by
            R_B[i, a, 2] = bz
            # tip point: p_b - dL bz + R_B (r, 0, z)
            P_tip[i, a] = p_b[i, a] - dL * bz + r * bx + z * bz
            # tip rotation R_B ry(theta) rz(-alpha)
            tx = bx * ct - bz * st
            tz = bx * st + bz * ct
            R_ring[i + 1, a, 0] = tx * ca - by * sa
            R_ring[i + 1, a, 1] = tx * sa + by * ca
            R_ring[i + 1, a, 2] = tz
            p_ring[i + 1, a] = P_tip[i, a] - dL * tz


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


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _iteration_map(x, tensions, unloading, ext_ring, ext_local, ext_force, beam, ring_pre,
                   node_ring, node_local, n_nodes, cross, material, mu, variant,
                   R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span, T_span, S_span,
                   loads, EI_used, gx):
    """One application of the fixed-point map: writes g(x) into ``gx`` and every intermediate
    quantity (frames, cable nodes, span tensions, beam loads) into the work arrays.

    Returns ``_MAP_OK``, or ``_MAP_BUCKLED`` when a beam's load-stiffness matrix lost
    definiteness under the iterate's loads (its axial load was then reduced for this step).
    """
    n = x.shape[0]
    _chain(x, beam, ring_pre, R_ring, p_ring, R_b, p_b, R_B, P_tip)
    cable_spans(R_ring, p_ring, node_ring, node_local, n_nodes, tensions, unloading, mu, P_node,
                u_span, L_span, T_span, S_span, False)
    mat_model = int(material[0])
    E = material[1]
    code = _MAP_OK
    for i in range(n):
        F0 = 0.0
        F1 = 0.0
        F2 = 0.0
        M0 = 0.0
        M1 = 0.0
        M2 = 0.0
        for a in range(cross.shape[0]):
            j = cross[a, i]
            if j < 0:
                continue
            t = T_span[a, j]
            f0 = -t * u_span[a, j, 0]
            f1 = -t * u_span[a, j, 1]
            f2 = -t * u_span[a, j, 2]
            r0 = P_node[a, j, 0] - P_tip[i, 0]
            r1 = P_node[a, j, 1] - P_tip[i, 1]
            r2 = P_node[a, j, 2] - P_tip[i, 2]
            F0 += f0
            F1 += f1
            F2 += f2
            M0 += r1 * f2 - r2 * f1
            M1 += r2 * f0 - r0 * f2
            M2 += r0 * f1 - r1 * f0
        for e in range(ext_ring.shape[0]):
            k = ext_ring[e]
            if k <= i:  # acts on ring k: loads beams 0..k-1 only (0-based beam i tip is ring i+1)
                continue
            f0 = ext_force[e, 0]
            f1 = ext_force[e, 1]
            f2 = ext_force[e, 2]
            q0 = (p_ring[k, 0] + R_ring[k, 0, 0] * ext_local[e, 0]
                  + R_ring[k, 0, 1] * ext_local[e, 1] + R_ring[k, 0, 2] * ext_local[e, 2])
            q1 = (p_ring[k, 1] + R_ring[k, 1, 0] * ext_local[e, 0]
                  + R_ring[k, 1, 1] * ext_local[e, 1] + R_ring[k, 1, 2] * ext_local[e, 2])
            q2 = (p_ring[k, 2] + R_ring[k, 2, 0] * ext_local[e, 0]
                  + R_ring[k, 2, 1] * ext_local[e, 1] + R_ring[k, 2, 2] * ext_local[e, 2])
            r0 = q0 - P_tip[i, 0]
            r1 = q1 - P_tip[i, 1]
            r2 = q2 - P_tip[i, 2]
            F0 += f0
            F1 += f1
            F2 += f2
            M0 += r1 * f2 - r2 * f1
            M1 += r2 * f0 - r0 * f2
            M2 += r0 * f1 - r1 * f0
        # into the bending frame: F_r = x, F_z = z, M = y component
        Fr = R_B[i, 0, 0] * F0 + R_B[i, 1, 0] * F1 + R_B[i, 2, 0] * F2
        Fz = R_B[i, 0, 2] * F0 + R_B[i, 1, 2] * F1 + R_B[i, 2, 2] * F2
        Mb = R_B[i, 0, 1] * M0 + R_B[i, 1, 1] * M1 + R_B[i, 2, 1] * M2
        loads[i, 0] = Fr
        loads[i, 1] = Fz
        loads[i, 2] = Mb
        h = beam[i, 1]
        # secant stiffness at the mean bending moment along the beam, M + F_r h / 2
        EI = secant_stiffness(Mb + 0.5 * h * Fr, E, material[2], material[3], beam[i, 3],
                              beam[i, 2], mat_model)
        EI_used[i] = EI
        # axial number scaled so that the elongation stays F_z / (E A) h (linear in tension)
        f = Fr * h * h / EI
        p = Fz * h * h / EI
        m = Mb * h / EI
        ea = beam[i, 7] * EI / beam[i, 6]
        y, th, xa, ok = beam_response(f, p, m, ea, beam[i, 5], variant)
        if not ok:
            # The iterate's loads would buckle this beam (typically the first iterate from
            # straight: full compression and moment before any deflection relieves them).
            # Take a safeguarded step with the axial load halved until the beam is stable,
            # and flag the iterate: a fixed point reached with a flagged beam is rejected.
            code = _MAP_BUCKLED
            for _ in range(60):
                p *= 0.5
                y, th, xa, ok = beam_response(f, p, m, ea, beam[i, 5], variant)
                if ok:
                    break
        gx[i, 0] = y * h
        gx[i, 1] = h * (1.0 + xa)
        gx[i, 2] = th
    return code


@njit(cache=True, error_model="numpy")
def _residual(x, gx, beam):
    """max over beams of max(|d theta|, |d r| / h, |d z| / h); inf if any is NaN or inf."""
    res = 0.0
    for i in range(x.shape[0]):
        h = beam[i, 1]
        for d in (abs(gx[i, 2] - x[i, 2]), abs(gx[i, 0] - x[i, 0]) / h,
                  abs(gx[i, 1] - x[i, 1]) / h):
            if not (d < np.inf):  # NaN compares false: caught here, never lost in a max
                return np.inf
            if d > res:
                res = d
    return res


@njit(cache=True, error_model="numpy")
def solve_linear_in_place(A, b, n):
    """Solve A[:n, :n] y = b[:n] by Gaussian elimination with partial pivoting, overwriting A
    and leaving y in b (small dense systems: Anderson's normal equations, the rod's Newton
    steps). Returns False, with b undefined, if a pivot is exactly zero."""
    for p in range(n):
        piv = p
        for q in range(p + 1, n):
            if abs(A[q, p]) > abs(A[piv, p]):
                piv = q
        if A[piv, p] == 0.0:
            return False
        if piv != p:
            for c in range(n):
                A[p, c], A[piv, c] = A[piv, c], A[p, c]
            b[p], b[piv] = b[piv], b[p]
        for q in range(p + 1, n):
            fac = A[q, p] / A[p, p]
            for c in range(p, n):
                A[q, c] -= fac * A[p, c]
            b[q] -= fac * b[p]
    for p in range(n - 1, -1, -1):
        s = b[p]
        for c in range(p + 1, n):
            s -= A[p, c] * b[c]
        b[p] = s / A[p, p]
    return True


@njit(cache=True, error_model="numpy")
def anderson_step(xf, gf, F_hist, G_hist, f_prev, g_prev, n_hist, head, m, x_next, A, rhs):
    """Anderson (type II) update from the current x, g(x) (flattened, scaled).

    Keeps the last ``m`` differences of f = g - x and of g in ring buffers; solves the small
    least-squares problem min ||f - dF gamma|| by regularised normal equations and writes
    x_next = g - dG gamma. ``A`` (m, m) and ``rhs`` (m,) are scratch space.
    Returns the new (n_hist, head).
    """
    nv = xf.shape[0]
    if n_hist >= 0:  # not the first call: push the newest differences
        for k in range(nv):
            F_hist[head, k] = (gf[k] - xf[k]) - f_prev[k]
            G_hist[head, k] = gf[k] - g_prev[k]
        head = (head + 1) % m
        n_hist = min(n_hist + 1, m)
    else:
        n_hist = 0
    for k in range(nv):
        f_prev[k] = gf[k] - xf[k]
        g_prev[k] = gf[k]
    if n_hist == 0:
        for k in range(nv):
            x_next[k] = gf[k]
        return n_hist, head
    for p in range(n_hist):
        for q in range(p, n_hist):
            s = 0.0
            for k in range(nv):
                s += F_hist[p, k] * F_hist[q, k]
            A[p, q] = s
            A[q, p] = s
        s = 0.0
        for k in range(nv):
            s += F_hist[p, k] * f_prev[k]
        rhs[p] = s
    trace = 0.0
    for p in range(n_hist):
        trace += A[p, p]
    reg = 1e-12 * trace + 1e-300
    for p in range(n_hist):
        A[p, p] += reg
    solve_linear_in_place(A, rhs, n_hist)  # rhs becomes gamma
    for k in range(nv):
        s = gf[k]
        for p in range(n_hist):
            s -= G_hist[p, k] * rhs[p]
        x_next[k] = s
    return n_hist, head


@njit(cache=True, error_model="numpy")
def _pack(x, beam, out):
    """Scaled flat vector of a state: (r / h, z / h, theta) per beam."""
    for i in range(x.shape[0]):
        h = beam[i, 1]
        out[3 * i] = x[i, 0] / h
        out[3 * i + 1] = x[i, 1] / h
        out[3 * i + 2] = x[i, 2]


@njit(cache=True, error_model="numpy")
def _unpack(v, beam, x):
    for i in range(x.shape[0]):
        h = beam[i, 1]
        x[i, 0] = v[3 * i] * h
        x[i, 1] = v[3 * i + 1] * h
        x[i, 2] = v[3 * i + 2]


@njit(cache=True, error_model="numpy")
def _work_arrays(n, nc, J):
    """Scratch arrays of one iteration map: ring frames, beam frames, tip points, cable nodes,
    span directions, lengths, tensions and accumulated angles, beam loads, EI, g(x)."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3, 3)),
            np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((nc, J, 3)),
            np.empty((nc, J, 3)), np.empty((nc, J)), np.empty((nc, J)), np.empty((nc, J)),
            np.empty((n, 3)), np.empty(n), np.empty((n, 3)))


@njit(cache=True, error_model="numpy")
def _iterate(x, tensions, unloading, ext_ring, ext_local, ext_force, beam, ring_pre, node_ring,
             node_local, n_nodes, cross, material, mu, variant, tol, max_iter, m_aa,
             max_beam_angle, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span,
             T_span, S_span, loads, EI_used, gx, xf, gf, x_next, F_hist, G_hist, f_prev, g_prev):
    """Anderson-accelerated fixed-point iteration from ``x`` (updated in place).

    On return ``x`` is the last iterate x_k, the work arrays hold the map's quantities at x_k
    and the result is (status, map evaluations, max|g(x_k) - x_k|).
    """
    n = x.shape[0]
    mm = F_hist.shape[0]
    A = np.empty((mm, mm))
    rhs = np.empty(mm)
    n_hist = -1
    head = 0
    best = np.inf
    res = np.inf
    for it in range(1, max_iter + 1):
        code = _iteration_map(x, tensions, unloading, ext_ring, ext_local, ext_force, beam,
                              ring_pre, node_ring, node_local, n_nodes, cross, material, mu,
                              variant, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span,
                              L_span, T_span, S_span, loads, EI_used, gx)
        res = _residual(x, gx, beam)
        if not (res < np.inf):
            return NON_FINITE, it, res
        if res < tol:
            # a fixed point at which a beam is past its buckling load is no valid equilibrium;
            # its residual is not defined (the map was evaluated with a reduced axial load)
            if code != _MAP_OK:
                return DIVERGED, it, np.inf
            return CONVERGED, it, res
        too_far = False
        for i in range(n):
            if abs(x[i, 2]) > max_beam_angle:
                too_far = True
        if too_far or res > 1e6 * max(best, tol):
            return DIVERGED, it, res
        if it == max_iter:
            return MAX_ITERATIONS, it, res
        if m_aa > 0:
            if res > 10.0 * best:  # acceleration lost its way: restart from the plain step
                n_hist = -1
                head = 0
            _pack(x, beam, xf)
            _pack(gx, beam, gf)
            n_hist, head = anderson_step(xf, gf, F_hist, G_hist, f_prev, g_prev, n_hist,
                                          head, mm, x_next, A, rhs)
            _unpack(x_next, beam, x)
        else:
            for i in range(n):
                for c in range(3):
                    x[i, c] = gx[i, c]
        best = min(best, res)
    return MAX_ITERATIONS, max_iter, res


# Load continuation (shared by the core and the rod): lambda from 0.25, doubled on success,
# halved on failure, at most 24 attempts.
CONTINUATION_FIRST_STEP = 0.25
CONTINUATION_MAX_STEPS = 24


@njit(cache=True, error_model="numpy")
def scale_loads(lam, tensions, ext_force, t_out, f_out):
    """t_out = lam * tensions and f_out = lam * ext_force (one load-continuation level)."""
    for a in range(tensions.shape[0]):
        t_out[a] = lam * tensions[a]
    for e in range(ext_force.shape[0]):
        for c in range(3):
            f_out[e, c] = lam * ext_force[e, c]


@njit(cache=True, error_model="numpy")
def next_load_step(lam, lam_try, step, converged):
    """(lam, step) after an attempt at ``lam_try``: a success moves to it and doubles the step
    (at most the rest of the load), a failure keeps ``lam`` and halves the step."""
    if converged:
        return lam_try, min(2.0 * step, 1.0 - lam_try)
    return lam, 0.5 * step


@njit(cache=True, error_model="numpy")
def solve_one(tensions, unloading, ext_ring, ext_local, ext_force, x0, beam, ring_pre,
              node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
              straight_lengths, variant, tol, max_iter, m_aa, max_beam_angle, continuation,
              state, T_beam_base, T_beam_tip, tip_pose, cable_points, span_tensions,
              cable_lengths, base_wrench, peak_strain, beam_loads):
    """Solve one load case and fill its outputs; returns (status, iterations, residual).

    First a direct solve from ``x0``. If it fails and ``continuation`` is set, the load is
    applied in steps (tensions and external forces scaled by lambda in (0, 1], each step warm
    started from the last converged one; a failed step is halved, at most 24 steps), which
    follows the equilibrium branch where the plain iteration from straight overshoots (the
    first iterate sees the full moment on a beam that has not yet bent). ``iterations`` counts
    every map evaluation. The state returned is the last iterate x_k; its residual
    max|g(x_k) - x_k| (theta in rad, r and z over the beam length) is reported and every
    output is evaluated at x_k.
    """
    n = beam.shape[0]
    (R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span, T_span, S_span, loads,
     EI_used, gx) = _work_arrays(n, node_ring.shape[0], node_ring.shape[1])
    nv = 3 * n
    xf = np.empty(nv)
    gf = np.empty(nv)
    x_next = np.empty(nv)
    mm = max(m_aa, 1)
    F_hist = np.zeros((mm, nv))
    G_hist = np.zeros((mm, nv))
    f_prev = np.zeros(nv)
    g_prev = np.zeros(nv)
    x = x0.copy()
    status, total, res = _iterate(
        x, tensions, unloading, ext_ring, ext_local, ext_force, beam, ring_pre, node_ring,
        node_local, n_nodes, cross, material, mu, variant, tol, max_iter, m_aa,
        max_beam_angle, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span, T_span, S_span,
        loads, EI_used, gx, xf, gf, x_next, F_hist, G_hist, f_prev, g_prev)
    if status != CONVERGED and continuation and status != NON_FINITE:
        x_ok = x0.copy()
        t_scaled = tensions.copy()
        f_scaled = ext_force.copy()
        lam = 0.0
        step = CONTINUATION_FIRST_STEP
        for _ in range(CONTINUATION_MAX_STEPS):
            lam_try = min(1.0, lam + step)
            scale_loads(lam_try, tensions, ext_force, t_scaled, f_scaled)
            for i in range(n):
                for c in range(3):
                    x[i, c] = x_ok[i, c]
            status, it, res = _iterate(
                x, t_scaled, unloading, ext_ring, ext_local, f_scaled, beam, ring_pre,
                node_ring, node_local, n_nodes, cross, material, mu, variant, tol, max_iter,
                m_aa, max_beam_angle, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span,
                L_span, T_span, S_span, loads, EI_used, gx, xf, gf, x_next, F_hist, G_hist, f_prev,
                g_prev)
            total += it
            if status == CONVERGED:
                if lam_try == 1.0:
                    break
                for i in range(n):
                    for c in range(3):
                        x_ok[i, c] = x[i, c]
            lam, step = next_load_step(lam, lam_try, step, status == CONVERGED)
        if lam_try < 1.0 or status != CONVERGED:
            # the full load was not reached: report the last attempt's iterate, with its
            # residual under the full load
            if status == CONVERGED:
                status = MAX_ITERATIONS
            res = _evaluate_at(x, tensions, unloading, ext_ring, ext_local, ext_force, beam,
                               ring_pre, node_ring, node_local, n_nodes, cross, material, mu,
                               variant, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span,
                               L_span, T_span, S_span, loads, EI_used, gx)
    _outputs(x, tensions, unloading, mu, ext_ring, ext_local, ext_force, beam, ring_pre,
             node_ring, n_nodes,
             cross, material, T_base_sensor, straight_lengths, R_ring, p_ring, R_b, p_b,
             P_tip, P_node, u_span, L_span, T_span, S_span, loads, EI_used, state, T_beam_base,
             T_beam_tip, tip_pose, cable_points, span_tensions, cable_lengths, base_wrench,
             peak_strain, beam_loads)
    return status, total, res


@njit(cache=True, error_model="numpy")
def _evaluate_at(x, tensions, unloading, ext_ring, ext_local, ext_force, beam, ring_pre,
                 node_ring, node_local, n_nodes, cross, material, mu, variant, R_ring, p_ring,
                 R_b, p_b, R_B, P_tip, P_node, u_span, L_span, T_span, S_span, loads, EI_used, gx):
    """One map evaluation at ``x`` under the full load; returns the residual (inf if a beam
    is past buckling there)."""
    code = _iteration_map(x, tensions, unloading, ext_ring, ext_local, ext_force, beam,
                          ring_pre, node_ring, node_local, n_nodes, cross, material, mu,
                          variant, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span,
                          T_span, S_span, loads, EI_used, gx)
    return _residual(x, gx, beam) if code == _MAP_OK else np.inf


@njit(cache=True, error_model="numpy")
def _outputs(x, tensions, unloading, mu, ext_ring, ext_local, ext_force, beam, ring_pre,
             node_ring, n_nodes, cross, material, T_base_sensor, straight_lengths, R_ring, p_ring, R_b, p_b, P_tip,
             P_node, u_span, L_span, T_span, S_span, loads, EI_used, state, T_beam_base, T_beam_tip,
             tip_pose, cable_points, span_tensions, cable_lengths, base_wrench, peak_strain,
             beam_loads):
    n = beam.shape[0]
    sgn = 1.0 if unloading else -1.0
    for i in range(n):
        for c in range(3):
            state[i, c] = x[i, c]
            beam_loads[i, c] = loads[i, c]
            for d in range(3):
                T_beam_base[i, c, d] = R_b[i, c, d]
                T_beam_tip[i, c, d] = R_ring[i + 1, c, d]
            T_beam_base[i, c, 3] = p_b[i, c]
            T_beam_tip[i, c, 3] = p_ring[i + 1, c]
        for c in range(3):
            T_beam_base[i, 3, c] = 0.0
            T_beam_tip[i, 3, c] = 0.0
        T_beam_base[i, 3, 3] = 1.0
        T_beam_tip[i, 3, 3] = 1.0
        # peak bending moment: at the tip (M) or the effective root (M + z F_r - r F_z)
        m_root = loads[i, 2] + x[i, 1] * loads[i, 0] - x[i, 0] * loads[i, 1]
        m_peak = max(abs(loads[i, 2]), abs(m_root))
        kappa = curvature_from_moment(m_peak, material[1], material[2], material[3],
                                      beam[i, 3], beam[i, 2], int(material[0]))
        peak_strain[i] = kappa * beam[i, 2] / 2.0
    # tip frame: last ring * its cap
    for c in range(3):
        for d in range(4):
            s = 0.0
            for e in range(3):
                s += R_ring[n, c, e] * ring_pre[n, e, d]
            if d == 3:
                s += p_ring[n, c]
            tip_pose[c, d] = s
    tip_pose[3, 0] = 0.0
    tip_pose[3, 1] = 0.0
    tip_pose[3, 2] = 0.0
    tip_pose[3, 3] = 1.0
    # cables; and the base wrench = what the robot exerts on its base plane (cut just distal
    # of the base entries): span 0 of every cable pulls back along itself, plus external loads
    W = np.zeros(6)
    for a in range(node_ring.shape[0]):
        nn = n_nodes[a]
        total = 0.0
        for j in range(node_ring.shape[1]):
            for c in range(3):
                cable_points[a, j, c] = P_node[a, j, c] if j < nn else np.nan
            if j < span_tensions.shape[1]:
                span_tensions[a, j] = (tensions[a] * math.exp(sgn * mu * S_span[a, j])
                                       if j < nn - 1 else np.nan)
            if j < nn - 1:
                total += L_span[a, j]
        cable_lengths[a, 0] = total
        cable_lengths[a, 1] = total - straight_lengths[a]
        t = tensions[a] * math.exp(sgn * mu * S_span[a, 0])
        f0 = -t * u_span[a, 0, 0]
        f1 = -t * u_span[a, 0, 1]
        f2 = -t * u_span[a, 0, 2]
        _add_wrench(W, P_node[a, 0, 0], P_node[a, 0, 1], P_node[a, 0, 2], f0, f1, f2)
    for e in range(ext_ring.shape[0]):
        k = ext_ring[e]
        if k < 0:
            continue
        q = np.empty(3)
        for c in range(3):
            q[c] = (p_ring[k, c] + R_ring[k, c, 0] * ext_local[e, 0]
                    + R_ring[k, c, 1] * ext_local[e, 1] + R_ring[k, c, 2] * ext_local[e, 2])
        _add_wrench(W, q[0], q[1], q[2], ext_force[e, 0], ext_force[e, 1], ext_force[e, 2])
    # express at the sensor frame: F_s = R^T F, M_s = R^T (M - p x F)
    p0 = T_base_sensor[0, 3]
    p1 = T_base_sensor[1, 3]
    p2 = T_base_sensor[2, 3]
    m0 = W[3] - (p1 * W[2] - p2 * W[1])
    m1 = W[4] - (p2 * W[0] - p0 * W[2])
    m2 = W[5] - (p0 * W[1] - p1 * W[0])
    for c in range(3):
        base_wrench[c] = (T_base_sensor[0, c] * W[0] + T_base_sensor[1, c] * W[1]
                          + T_base_sensor[2, c] * W[2])
        base_wrench[3 + c] = (T_base_sensor[0, c] * m0 + T_base_sensor[1, c] * m1
                              + T_base_sensor[2, c] * m2)


@njit(cache=True, error_model="numpy")
def _add_wrench(W, q0, q1, q2, f0, f1, f2):
    W[0] += f0
    W[1] += f1
    W[2] += f2
    W[3] += q1 * f2 - q2 * f1
    W[4] += q2 * f0 - q0 * f2
    W[5] += q0 * f1 - q1 * f0


# ---------------------------------------------------------------------------------------
# Flat-buffer entry points. A call from Python pays numba's type dispatch per argument, so the
# batch entry points take a handful of flat float64/int64 buffers instead of ~40 arrays; each
# buffer holds its quantities as contiguous blocks of shape (B, ...) so that Python reads the
# outputs as reshaped views. The layouts are defined once, in ccrobot.statics.layout.
# ---------------------------------------------------------------------------------------

# option slots of the ``opts`` buffer
(OPT_VARIANT, OPT_TOL, OPT_MAX_ITER, OPT_ANDERSON, OPT_MAX_ANGLE, OPT_CONTINUATION,
 OPT_FULL_OUTPUT) = range(7)
N_OPTS = 7


@njit(cache=True, error_model="numpy")
def model_views(fmodel, imodel):
    """Views of the model arrays inside the flat model buffers (see layout.pack_model)."""
    n = imodel[0]
    J = imodel[1]
    nc = imodel[2]
    node_ring = imodel[3:3 + nc * J].reshape((nc, J))
    o = 3 + nc * J
    n_nodes = imodel[o:o + nc]
    o += nc
    cross = imodel[o:o + nc * n].reshape((nc, n))
    mu = fmodel[0]
    material = fmodel[1:5]
    T_base_sensor = fmodel[5:21].reshape((4, 4))
    o = 21
    straight_lengths = fmodel[o:o + nc]
    o += nc
    beam = fmodel[o:o + 8 * n].reshape((n, 8))
    o += 8 * n
    ring_pre = fmodel[o:o + 16 * (n + 1)].reshape((n + 1, 4, 4))
    o += 16 * (n + 1)
    node_local = fmodel[o:o + 3 * nc * J].reshape((nc, J, 3))
    return (beam, ring_pre, node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
            straight_lengths)


@njit(cache=True, error_model="numpy")
def _block(buf, starts, k, B, b, size):
    """Element b's slice of block k of a block-layout buffer."""
    o = starts[k] * B + b * size
    return buf[o:o + size]


@njit(cache=True, error_model="numpy")
def _run_element(b, B, fin, fmodel, imodel, opts, fout, iout, evaluate_only):
    (beam, ring_pre, node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
     straight_lengths) = model_views(fmodel, imodel)
    n = beam.shape[0]
    nc = node_ring.shape[0]
    J = node_ring.shape[1]
    n_ext = imodel[3 + nc * J + nc + nc * n]
    # input blocks: tensions (nc), unloading (1), ext_ring (n_ext), ext_local (3 n_ext),
    # ext_force (3 n_ext), x0 (3 n)
    ins = np.empty(7, dtype=np.int64)
    ins[0] = 0
    ins[1] = ins[0] + nc
    ins[2] = ins[1] + 1
    ins[3] = ins[2] + n_ext
    ins[4] = ins[3] + 3 * n_ext
    ins[5] = ins[4] + 3 * n_ext
    ins[6] = ins[5] + 3 * n
    tensions = _block(fin, ins, 0, B, b, nc)
    unloading = _block(fin, ins, 1, B, b, 1)[0] != 0.0
    er = _block(fin, ins, 2, B, b, n_ext)
    ext_ring = np.empty(n_ext, dtype=np.int64)
    for e in range(n_ext):
        ext_ring[e] = int(er[e])
    ext_local = _block(fin, ins, 3, B, b, 3 * n_ext).reshape((n_ext, 3))
    ext_force = _block(fin, ins, 4, B, b, 3 * n_ext).reshape((n_ext, 3))
    x0 = _block(fin, ins, 5, B, b, 3 * n).reshape((n, 3))
    # output blocks, in layout.OUTPUTS order
    outs = np.empty(12, dtype=np.int64)
    full = opts[OPT_FULL_OUTPUT] != 0.0
    # blocks 1, 2, 4, 5 (frames, cable points, span tensions) are left out of a light output
    # buffer: they are then written to scratch space and dropped
    heavy = 1 if full else 0
    sizes = np.array([3 * n, heavy * 16 * n, heavy * 16 * n, 16, heavy * 3 * nc * J,
                      heavy * nc * (J - 1), 2 * nc, 6, n, 3 * n, 1], dtype=np.int64)
    outs[0] = 0
    for k in range(11):
        outs[k + 1] = outs[k] + sizes[k]
    state = _block(fout, outs, 0, B, b, sizes[0]).reshape((n, 3))
    tip_pose = _block(fout, outs, 3, B, b, sizes[3]).reshape((4, 4))
    if full:
        T_beam_base = _block(fout, outs, 1, B, b, sizes[1]).reshape((n, 4, 4))
        T_beam_tip = _block(fout, outs, 2, B, b, sizes[2]).reshape((n, 4, 4))
        cable_points = _block(fout, outs, 4, B, b, sizes[4]).reshape((nc, J, 3))
        span_tensions = _block(fout, outs, 5, B, b, sizes[5]).reshape((nc, J - 1))
    else:
        T_beam_base = np.empty((n, 4, 4))
        T_beam_tip = np.empty((n, 4, 4))
        cable_points = np.empty((nc, J, 3))
        span_tensions = np.empty((nc, J - 1))
    cable_lengths = _block(fout, outs, 6, B, b, sizes[6]).reshape((nc, 2))
    base_wrench = _block(fout, outs, 7, B, b, sizes[7])
    peak_strain = _block(fout, outs, 8, B, b, sizes[8])
    beam_loads = _block(fout, outs, 9, B, b, sizes[9]).reshape((n, 3))
    residual = _block(fout, outs, 10, B, b, 1)
    variant = int(opts[OPT_VARIANT])
    if evaluate_only:
        _evaluate_one(tensions, unloading, ext_ring, ext_local, ext_force, x0, beam, ring_pre,
                      node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
                      straight_lengths, variant, state, T_beam_base, T_beam_tip, tip_pose,
                      cable_points, span_tensions, cable_lengths, base_wrench, peak_strain,
                      beam_loads, residual)
        iout[b, 0] = -1
        iout[b, 1] = 0
        return
    st, it, res = solve_one(
        tensions, unloading, ext_ring, ext_local, ext_force, x0, beam, ring_pre, node_ring,
        node_local, n_nodes, cross, material, mu, T_base_sensor, straight_lengths, variant,
        opts[OPT_TOL], int(opts[OPT_MAX_ITER]), int(opts[OPT_ANDERSON]), opts[OPT_MAX_ANGLE],
        opts[OPT_CONTINUATION] != 0.0, state, T_beam_base, T_beam_tip, tip_pose, cable_points,
        span_tensions, cable_lengths, base_wrench, peak_strain, beam_loads)
    iout[b, 0] = st
    iout[b, 1] = it
    residual[0] = res


@njit(cache=True, error_model="numpy")
def run_serial(fin, fmodel, imodel, opts, fout, iout, evaluate_only):
    """Solve (or only evaluate) every element of a batch in this thread."""
    B = iout.shape[0]
    for b in range(B):
        _run_element(b, B, fin, fmodel, imodel, opts, fout, iout, evaluate_only)


@njit(cache=True, parallel=True, error_model="numpy")
def run_parallel(n_chunks, fin, fmodel, imodel, opts, fout, iout):
    """Solve a batch spread over the cores, in ``n_chunks`` contiguous chunks."""
    B = iout.shape[0]
    for c in prange(n_chunks):
        for b in range(c * B // n_chunks, (c + 1) * B // n_chunks):
            _run_element(b, B, fin, fmodel, imodel, opts, fout, iout, False)


@njit(cache=True, error_model="numpy")
def _evaluate_one(tensions, unloading, ext_ring, ext_local, ext_force, x, beam, ring_pre,
                  node_ring, node_local, n_nodes, cross, material, mu, T_base_sensor,
                  straight_lengths, variant, state, T_beam_base, T_beam_tip, tip_pose,
                  cable_points, span_tensions, cable_lengths, base_wrench, peak_strain,
                  beam_loads, residual):
    """Outputs at a given state ``x`` with its fixed-point residual; no iteration. Used for
    the reference loop solver's results and for user-given shapes."""
    n = beam.shape[0]
    (R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span, L_span, T_span, S_span, loads,
     EI_used, gx) = _work_arrays(n, node_ring.shape[0], node_ring.shape[1])
    residual[0] = _evaluate_at(x, tensions, unloading, ext_ring, ext_local, ext_force, beam,
                               ring_pre, node_ring, node_local, n_nodes, cross, material, mu,
                               variant, R_ring, p_ring, R_b, p_b, R_B, P_tip, P_node, u_span,
                               L_span, T_span, S_span, loads, EI_used, gx)
    _outputs(x, tensions, unloading, mu, ext_ring, ext_local, ext_force, beam, ring_pre,
             node_ring, n_nodes,
             cross, material, T_base_sensor, straight_lengths, R_ring, p_ring, R_b, p_b, P_tip,
             P_node, u_span, L_span, T_span, S_span, loads, EI_used, state, T_beam_base, T_beam_tip,
             tip_pose, cable_points, span_tensions, cable_lengths, base_wrench, peak_strain,
             beam_loads)
