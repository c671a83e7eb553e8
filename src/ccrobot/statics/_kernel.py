"""Compiled group-parallel solver of the static model (Algorithm 1 of the paper).

One iteration of the fixed-point map ``x -> g(x)`` (``_iteration_map``) does, for a state
x = (r_i, z_i, theta_i) of every beam:

1. chain: ring and beam frames by the product of exponentials (paper Eq. Ts1_1, model.md 1;
   :func:`ccrobot.kinematics.ring_frames_from_state`);
2. cable nodes in their ring frames, span directions and deflection angles (Eq. delta, with
   atan2 for accuracy near zero; :func:`ccrobot.cables.cable_spans`);
3. capstan friction: T_j = T0 exp(-/+ mu S_j), S_j the deflection accumulated proximal to
   span j, base entry included (Eq. T_trans as corrected by model.md 2);
4. cut-section loads at every beam tip (distal free body): each cable span crossing the cut
   pulls back along itself, external loads act on the beams proximal to their ring;
5. loads into each beam's base frame, the material's secant stiffness, and **all beams solved
   at once** by the TBCM (the paper's N x 3 "group-parallel" step).

The fixed point is accelerated by Anderson mixing (type II, depth ``m``, restarted when the
residual grows; :func:`ccrobot.numerics.anderson_step`), which removes the period-2
oscillation of the plain iteration at large deflection (model.md 4). Exit codes are the
:class:`ccrobot.statics.Status` values.

The functions take a few named tuples of arrays (numba compiles them as structs): ``Model``
(the robot), ``Loads`` (one load case), ``Work`` (scratch of one map evaluation, in
:mod:`ccrobot.statics._scratch` with its allocation), ``Accel``
(Anderson history), ``Options`` and ``Outputs``. The flat-buffer entry points that Python
calls are in :mod:`ccrobot.statics._entry`. The small helpers (state packing, residual,
scratch allocation) are inlined at numba's IR level (``inline="always"``), which saves
compiling and optimising them as separate functions.

Why it is fast: every scratch array is allocated once per batch range and reused from one
element to the next (:func:`solve_one` takes them), the constants of a solve (beam-angle
sines, the beams' TBCM coefficients, 1 / h) are computed once, transforms are stored as 3x3
rotations plus positions (no 4x4 products), and each batch element is independent, so a batch
is spread over the cores by threads (:mod:`ccrobot.statics._parallel`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ccrobot.beams.material import secant_stiffness_and_curvature
from ccrobot.beams.moment import mean_bending_moment
from ccrobot.beams.tbcm import response_from_coefficients
from ccrobot.cables import cable_spans
from ccrobot.kinematics import ring_frames_from_state
from ccrobot.numerics import (
    CONTINUATION_FIRST_STEP,
    anderson_step,
    continuation_stops,
    next_load_step,
    scale_loads,
)
from ccrobot.numerics.jit import inner
from ccrobot.statics._contact import (
    RIM_BUCKLED,
    RIM_FAILED,
    beam_contact_load,
    beam_with_rims,
    external_points,
    memory_tensions,
)
from ccrobot.statics._outputs import outputs as _outputs
from ccrobot.statics._scratch import (  # noqa: F401  (Work, Accel: the kernel's tuples)
    Accel,
    Work,
    _accel_arrays,
    _coefficients,
    _fresh_work,
    _pack,
    _residual,
    _unpack,
    _work_arrays,
)
from ccrobot.statics.status import (
    BEAM_ANGLE_LIMIT,
    BUCKLED,
    CONVERGED,
    DIVERGED,
    FRICTION_RUNAWAY,
    MAX_ITERATIONS,
    NO_EQUILIBRIUM_ON_LOAD_PATH,
    NON_FINITE,
    RIM_CONTACT_FAILED,
)

# Strict IEEE arithmetic but for signed zeros (nsz): no reassociation or contraction (fused
# multiply-adds), with which LLVM rounded by the context a function was compiled in, so that
# results depended on which kernels numba took from its cache, and no arcp (shared
# reciprocals); NaN/inf semantics and exact libm functions are kept (the status tests rely on
# them) (docs/speed.md, "Floating-point flags"; tests/statics/test_deterministic_kernel.py).
_FAST = {"nsz"}

# map return codes
_MAP_OK = 0
_MAP_BUCKLED = 1
_MAP_RIM_FAILED = 2

Model = namedtuple("Model", ["beam", "ring_pre", "node_ring", "node_local", "n_nodes", "cross",
                             "material", "mu", "T_base_sensor", "straight_lengths",
                             "entry_directions", "ft_mode"])
Model.__doc__ = "The robot's solver arrays (see ccrobot.statics.model.ModelArrays)."
Loads = namedtuple("Loads", ["tensions", "unloading", "ext_ring", "ext_local", "ext_force",
                             "ext_xi", "T_prev", "memory"])
Loads.__doc__ = ("One load case: tensions (8,) [N], unloading (bool), external load slots "
                 "ext_ring (E,) int, ext_local (E, 3) [m, ring or bending frame], ext_force "
                 "(E, 3) [N], ext_xi (E,) (fraction along beam ext_ring; 0: fixed in the ring), "
                 "T_prev (8, J - 1) [N] and memory (bool): friction with memory of T_prev.")
Options = namedtuple("Options", ["variant", "tol", "max_iter", "m_aa", "max_beam_angle",
                                 "continuation"])
Options.__doc__ = "Solver options (beam variant code, tol, max_iter, Anderson depth, ...)."
Outputs = namedtuple("Outputs", ["state", "T_beam_base", "T_beam_tip", "tip_pose",
                                 "cable_points", "span_tensions", "cable_lengths",
                                 "base_wrench", "peak_strain", "beam_loads", "sensed_wrench",
                                 "ring_gap", "rim_force"])
Outputs.__doc__ = "Views of one element's output blocks (see ccrobot.statics._layout)."


@inner(fastmath=_FAST)
def _iteration_map(x, loads_in, model, variant, work):
    """One application of the fixed-point map at state ``x`` (N, 3) under ``loads_in``
    (:class:`Loads`): writes g(x) into ``work.gx`` and every intermediate quantity (frames,
    cable nodes, span tensions, beam loads) into ``work`` (:class:`Work`).

    Returns ``_MAP_OK``, ``_MAP_BUCKLED`` when a beam's load-stiffness matrix lost
    definiteness under the iterate's loads (its axial load was then reduced for this step),
    or ``_MAP_RIM_FAILED`` when no rim force could hold a closing notch at zero gap.
    """
    tensions = loads_in.tensions
    ext_ring = loads_in.ext_ring
    ext_xi = loads_in.ext_xi
    ext_force = loads_in.ext_force
    beam = model.beam
    cross = model.cross
    material = model.material
    R_ring, p_ring, R_b, p_b = work.R_ring, work.p_ring, work.R_b, work.p_b
    R_B, P_tip, P_node, u_span = work.R_B, work.P_tip, work.P_node, work.u_span
    T_span, loads, gx, q_ext, c_ext = work.T_span, work.loads, work.gx, work.q_ext, work.c_ext
    kappa, coef = work.kappa, work.coef
    n = x.shape[0]
    ring_frames_from_state(x, beam, model.ring_pre, work.cs_alpha, R_ring, p_ring, R_b, p_b,
                           R_B, P_tip, work.cs_theta)
    # all_tensions a run-time False (bool(), not the constant): the signature that a call
    # from Python has, so the cable tests load this compiled function instead of compiling
    # it again
    cable_spans(R_ring, p_ring, model.node_ring, model.node_local, model.n_nodes, tensions,
                loads_in.unloading, model.mu, P_node, u_span, work.L_span, T_span,
                work.S_span, bool(False))  # noqa: UP018  (numba: not a literal type)
    if loads_in.memory:
        memory_tensions(tensions, loads_in.T_prev, model.n_nodes, work.S_span, model.mu,
                        work.dphi, T_span)
    external_points(x, loads_in, model, R_ring, p_ring, R_B, p_b, q_ext, c_ext)
    on_beam = False  # a contact on a beam (its root moment needs it)
    for e in range(ext_ring.shape[0]):
        if ext_ring[e] >= 0 and ext_xi[e] > 0.0:
            on_beam = True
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
        # contacts on this beam: beam_contact_load (tip-equivalent, separately)
        dFr = 0.0
        dFz = 0.0
        dM = 0.0
        for e in range(ext_ring.shape[0]):
            k = ext_ring[e]
            if ext_xi[e] > 0.0:  # on beam k: loads beams 0..k-1 fully, beam k through its tip
                if k == i:
                    a0, a1, a2 = beam_contact_load(i, e, loads_in, model, variant, R_B, P_tip,
                                                   q_ext, c_ext)
                    dFr += a0
                    dFz += a1
                    dM += a2
                    continue
                k += 1
            if k <= i:  # acts on ring k: loads beams 0..k-1 only (0-based beam i tip is ring i+1)
                continue
            f0 = ext_force[e, 0]
            f1 = ext_force[e, 1]
            f2 = ext_force[e, 2]
            r0 = q_ext[e, 0] - P_tip[i, 0]
            r1 = q_ext[e, 1] - P_tip[i, 1]
            r2 = q_ext[e, 2] - P_tip[i, 2]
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
        # the beam's load: its tip cut load plus the tip equivalent of a contact on it
        Fr += dFr
        Fz += dFz
        Mb += dM
        # secant stiffness at the mean bending moment along the beam (at the state); the
        # inverse material law warm-started from this beam's curvature of the last map
        M_mean = mean_bending_moment(Fr, Fz, Mb, x[i, 0], x[i, 1], x[i, 2])
        EI, kappa[i] = secant_stiffness_and_curvature(M_mean, material[1], material[2],
                                                      material[3], beam[i, 3], beam[i, 2],
                                                      int(material[0]), kappa[i])
        # axial number scaled so that the elongation stays F_z / (E A) h (linear in tension)
        f = Fr * h * h / EI
        p = Fz * h * h / EI
        m = Mb * h / EI
        ea = beam[i, 7] * EI / beam[i, 6]
        y, th, xa, ok = response_from_coefficients(_coefficients(coef, i), f, p, m, ea)
        N = 0.0
        lever = 0.0
        if not ok or xa * h + beam[i, 9] - beam[i, 8] * abs(th) <= 0.0:
            # the notch may close (|sin th| <= |th|; exact for dL = 0, conservative else):
            # the response with its rims as a unilateral contact. If the iterate's loads
            # would buckle the open beam (typically the first iterate from straight: full
            # compression and moment before any deflection relieves them), the rims of a
            # notch closed in the state share the compression; else beam_with_rims takes a
            # safeguarded step (axial load halved until the beam is stable) and the iterate
            # is flagged: a fixed point reached with a flagged beam is rejected.
            y, th, xa, EI, N, rim = beam_with_rims(Fr, Fz, Mb, x[i], beam[i], material,
                                                   variant)
            if rim == RIM_BUCKLED:
                code = _MAP_BUCKLED
            elif rim == RIM_FAILED and code == _MAP_OK:
                code = _MAP_RIM_FAILED
            # the moment arm of the rim force about the beam tip (x in the bending frame)
            lever = ((1.0 if th >= 0.0 else -1.0) * beam[i, 8] * math.cos(x[i, 2])
                     - beam[i, 4] * math.sin(x[i, 2]))
        work.EI_used[i] = EI
        work.rim_force[i] = N
        # root moment of the beam's loads (peak strain), a contact on the beam included
        # the section moments the beam itself carries (peak strain): its cut load less what
        # the rims of a closed notch carry, at the tip and at the root
        work.tip_moment[i] = loads[i, 2]
        work.root_moment[i] = loads[i, 2] + x[i, 1] * loads[i, 0] - x[i, 0] * loads[i, 1]
        if N != 0.0:
            work.tip_moment[i] -= lever * N
            work.root_moment[i] -= (x[i, 0] + lever) * N
        if on_beam:
            work.root_moment[i] += _contacts_about_root(i, loads_in, model, R_B, p_b, q_ext)
        gx[i, 0] = y * h
        gx[i, 1] = h * (1.0 + xa)
        gx[i, 2] = th
    return code


@inner(fastmath=_FAST)
def _contacts_about_root(i, loads_in, model, R_B, p_b, q_ext):
    """y moment (bending frame of beam i) about the beam's root point of the contacts that
    lie on beam i itself (their static part is not in the beam's tip cut load)."""
    dL = model.beam[i, 4]
    m = 0.0
    for e in range(loads_in.ext_ring.shape[0]):
        if loads_in.ext_xi[e] > 0.0 and loads_in.ext_ring[e] == i:
            f0 = loads_in.ext_force[e, 0]
            f1 = loads_in.ext_force[e, 1]
            f2 = loads_in.ext_force[e, 2]
            r0 = q_ext[e, 0] - (p_b[i, 0] - dL * R_B[i, 0, 2])
            r1 = q_ext[e, 1] - (p_b[i, 1] - dL * R_B[i, 1, 2])
            r2 = q_ext[e, 2] - (p_b[i, 2] - dL * R_B[i, 2, 2])
            m += (R_B[i, 0, 1] * (r1 * f2 - r2 * f1) + R_B[i, 1, 1] * (r2 * f0 - r0 * f2)
                  + R_B[i, 2, 1] * (r0 * f1 - r1 * f0))
    return m


@inner
def _iterate(x, loads_in, model, opts, work, acc):
    """Anderson-accelerated fixed-point iteration from ``x`` (updated in place).

    On return ``x`` is the last iterate x_k, ``work`` holds the map's quantities at x_k and
    the result is (status, map evaluations, max|g(x_k) - x_k|). Exits, checked in this order
    after every map evaluation: NON_FINITE (NaN / inf residual), CONVERGED (residual < tol;
    BUCKLED instead when a beam is past buckling at that fixed point), DIVERGED (residual >
    1e6 x the best one, or than tol), BEAM_ANGLE_LIMIT (a beam beyond ``max_beam_angle``),
    MAX_ITERATIONS.
    """
    n = x.shape[0]
    beam = model.beam
    gx = work.gx
    m_aa = opts.m_aa
    mm = acc.F_hist.shape[0]
    # int64, not the literals -1 and 0: a literal argument would compile anderson_step a
    # second time, specialised on it
    n_hist = np.int64(-1)
    head = np.int64(0)
    best = np.inf
    res = np.inf
    for it in range(1, opts.max_iter + 1):
        code = _iteration_map(x, loads_in, model, opts.variant, work)
        res = _residual(x, gx, work.inv_h)
        if not (res < np.inf):
            return NON_FINITE, it, res
        if res < opts.tol:
            # a fixed point at which a beam is past its buckling load is no valid equilibrium;
            # its residual is not defined (the map was evaluated with a reduced axial load)
            if code == _MAP_BUCKLED:
                return BUCKLED, it, np.inf
            if code == _MAP_RIM_FAILED:
                return RIM_CONTACT_FAILED, it, res
            return CONVERGED, it, res
        if res > 1e6 * max(best, opts.tol):
            return DIVERGED, it, res
        for i in range(n):
            if abs(x[i, 2]) > opts.max_beam_angle:
                return BEAM_ANGLE_LIMIT, it, res
        if it == opts.max_iter:
            return MAX_ITERATIONS, it, res
        if m_aa > 0:
            if res > 10.0 * best:  # acceleration lost its way: restart from the plain step
                n_hist = np.int64(-1)
                head = np.int64(0)
            _pack(x, work.inv_h, acc.xf)
            _pack(gx, work.inv_h, acc.gf)
            n_hist, head = anderson_step(acc.xf, acc.gf, acc.F_hist, acc.G_hist, acc.f_prev,
                                         acc.g_prev, n_hist, head, mm, acc.x_next, acc.A,
                                         acc.rhs)
            _unpack(acc.x_next, beam, x)
        else:
            for i in range(n):
                for c in range(3):
                    x[i, c] = gx[i, c]
        best = min(best, res)
    return MAX_ITERATIONS, opts.max_iter, res


@njit(cache=True, error_model="numpy", inline="always")
def solve_one(loads_in, x0, model, opts, out, work, acc, x):
    """Solve one load case and fill its outputs; returns (status, iterations, residual,
    load_fraction). ``work`` (:func:`_work_arrays`), ``acc`` (:func:`_accel_arrays`) and the
    state ``x`` (N, 3) are scratch, reused from one load case to the next (allocated once
    per batch call: a fresh set per case cost about 2 us); the result does not depend on
    what they held.

    First a direct solve from ``x0``. If it fails (other than NON_FINITE) and
    ``opts.continuation`` is set, the load is applied in steps (tensions and external forces
    scaled by lambda in (0, 1], :mod:`ccrobot.numerics.continuation`), each warm started from
    the last converged one, which follows the equilibrium branch where the plain iteration
    from straight overshoots (the first iterate sees the full moment on a beam that has not
    yet bent). If the full load is not reached, the status is NO_EQUILIBRIUM_ON_LOAD_PATH and
    the load fraction the last converged lambda (< 1); otherwise it is 1.0. ``iterations``
    counts every map evaluation. The state returned is the last iterate x_k; its residual
    max|g(x_k) - x_k| under the full load (theta in rad, r and z over the beam length) is
    reported and every output is evaluated at x_k.
    """
    n = model.beam.shape[0]
    _fresh_work(work)
    for i in range(n):
        for c in range(3):
            x[i, c] = x0[i, c]
    status, total, res = _iterate(x, loads_in, model, opts, work, acc)
    fraction = 1.0
    if loads_in.memory and status != CONVERGED and status != NON_FINITE:
        # with memory the load path is the caller's sequence of solves: scaling the drive
        # tensions from 0 would erase the memory, so there is no continuation
        status = FRICTION_RUNAWAY
    elif status != CONVERGED and opts.continuation and status != NON_FINITE:
        x_ok = x0.copy()
        scaled = Loads(loads_in.tensions.copy(), loads_in.unloading, loads_in.ext_ring,
                       loads_in.ext_local, loads_in.ext_force.copy(), loads_in.ext_xi,
                       loads_in.T_prev, loads_in.memory)
        lam = 0.0
        lam_try = 0.0
        step = CONTINUATION_FIRST_STEP
        cuts = 0
        attempts = 0
        while not continuation_stops(step, cuts, attempts):
            attempts += 1
            lam_try = min(1.0, lam + step)
            scale_loads(lam_try, loads_in.tensions, loads_in.ext_force, scaled.tensions,
                        scaled.ext_force)
            for i in range(n):
                for c in range(3):
                    x[i, c] = x_ok[i, c]
            status, it, res = _iterate(x, scaled, model, opts, work, acc)
            total += it
            if status == CONVERGED:
                if lam_try == 1.0:
                    break
                cuts = 0
                for i in range(n):
                    for c in range(3):
                        x_ok[i, c] = x[i, c]
            else:
                cuts += 1
            lam, step = next_load_step(lam, lam_try, step, status == CONVERGED)
        if lam_try < 1.0 or status != CONVERGED:
            # the full load was not reached: report the last attempt's iterate, with its
            # residual under the full load, and the load level last reached
            status = NO_EQUILIBRIUM_ON_LOAD_PATH
            fraction = lam
            res = _evaluate_at(x, loads_in, model, opts.variant, work)
    _outputs(x, loads_in, model, work, out)
    return status, total, res, fraction


@inner
def evaluate_one(loads_in, x, model, variant, tol, out):
    """Outputs at a given state ``x`` (N, 3) and its fixed-point residual under the full load;
    no iteration. Returns (status, residual): NON_FINITE if the map or residual is not finite,
    BUCKLED (residual inf) if a beam is past buckling at ``x``, CONVERGED if the residual is
    below ``tol``, MAX_ITERATIONS otherwise (no iteration budget was spent)."""
    n = model.beam.shape[0]
    work = _work_arrays(n, model.node_ring.shape[0], model.node_ring.shape[1],
                        loads_in.ext_ring.shape[0], model.beam, variant)
    code = _iteration_map(x, loads_in, model, variant, work)
    res = _residual(x, work.gx, work.inv_h)
    if not (res < np.inf):
        status = NON_FINITE
    elif code == _MAP_BUCKLED:
        status = BUCKLED
        res = np.inf
    elif code == _MAP_RIM_FAILED:
        status = RIM_CONTACT_FAILED
    elif res < tol:
        status = CONVERGED
    else:
        status = MAX_ITERATIONS
    _outputs(x, loads_in, model, work, out)
    return status, res


@njit(cache=True, error_model="numpy", inline="always")
def _evaluate_at(x, loads_in, model, variant, work):
    """One map evaluation at ``x``; returns the residual (inf if a beam is past buckling)."""
    code = _iteration_map(x, loads_in, model, variant, work)
    return _residual(x, work.gx, work.inv_h) if code != _MAP_BUCKLED else np.inf
