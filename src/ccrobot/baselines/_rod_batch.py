"""Load cases of the Cosserat rod baseline (compiled): the phases of one case (rims ignored,
then, if a notch passed through its neighbour, with the rims as a unilateral contact), load
continuation, and the batch loop. The rod equations and the solver are in
:mod:`ccrobot.baselines._rod_kernel`; the rims in :mod:`ccrobot.baselines._rod_rims`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccrobot.numerics import CONTINUATION_FIRST_STEP, next_load_step, scale_loads
from ccrobot.numerics.jit import copy_into
from ccrobot.statics.status import CONVERGED, NO_EQUILIBRIUM_ON_LOAD_PATH

from ._rod_kernel import iterate

#: The rims' flag (off, on) as run-time booleans: a constant False / True argument is typed
#: as two different literals, which compiled :func:`_solve_path`, ``iterate`` and the whole
#: shooting tree below them twice.
_RIMS = np.array([False, True])

#: The rod's load continuation: at most ``ROD_MAX_CUTS`` halvings of the load step in a row
#: from one converged level (a step down to 1/4096 of the one tried first from there), at
#: most ``ROD_MAX_ATTEMPTS`` attempts in all. Where a notch closes the rims-on solve can need a small step; the
#: bound is on the cuts, not on a total that a run of closures uses up.
ROD_MAX_CUTS = 12
ROD_MAX_ATTEMPTS = 96
#: Outer iterations of one attempt along the load path (a converged step takes <= ~55 on
#: the ``single`` scan at 12-30 N; one that stalls would run to ``max_iter``).
ROD_STEP_MAX_ITER = 60
#: An attempt with the rims ignored is abandoned once its shape has had a notch through its
#: neighbour by more than the notch's open gap on this many outer iterations (not
#: necessarily in a row): with load continuation to fall back on, the direct attempt
#: (max_iter) after ``ROD_DIRECT_MAX_THROUGH``, and at a standstill
#: (:data:`ccrobot.baselines._rod_kernel.STILL_REL`); a load step after
#: ``ROD_STEP_MAX_THROUGH``. Such an attempt has gone beyond a closure, and the rims-free path
#: only needs its first converged level with a gap < 0. On the ``single`` scan every
#: rims-free direct attempt from straight failed (5 % of the scan's passes); the load path
#: that follows starts with the Jacobian the attempt left.
ROD_DIRECT_MAX_THROUGH = 10
#: Traced per outer iteration on the ``single`` scan (12-30 N every 0.5 N): every failed
#: rims-free load step was that far through from its first iterations on and ran to
#: ROD_STEP_MAX_ITER or went non-finite (222 steps stopped at their 10th such iteration held
#: 40 % of the scan's passes, 56 % of them after their 3rd), while 5 of the 213 converged
#: steps were through on 3 or more iterations (3, 4, 6, 8 and 9: closing levels, which end
#: the rims-free path). A failed step is retried from the last converged level with a fresh
#: Jacobian and half the step whatever ended it; so a step abandoned that would have
#: converged moves the load path (and its bits; docs/baselines.md), one that would have failed
#: leaves it as it was.
ROD_STEP_MAX_THROUGH = 3
#: A load step's attempt with the rims on is cut back once it has taken more than this many
#: shooting passes (checked after each outer iteration): traced per attempt on the ``single``
#: scan and the ``dual`` cases of tests/baselines/test_rod_rims_scan.py, 254 of the 272
#: converged rims-on steps took fewer (median ~200), while the rims-on steps that failed
#: (at a standstill, at ROD_STEP_MAX_ITER or non-finite: a third of the scan's passes)
#: took 1,300-3,000 each (medians); their contact sets chatter (5-6 notches closed where the answer
#: has 1-2) around an inner Newton solve that fails every outer iteration. A step cut back
#: is retried from the last converged level with half the step, so a cut converging step
#: moves the load path (docs/baselines.md); the rims-free phase is never cut this way.
ROD_RIMS_STEP_MAX_PASSES = 800


@njit(cache=True, error_model="numpy", inline="always")
def _solve_path(
    tensions, friction, ext, rod, routing, opts, continuation, shape, cable, jac, rims, lam0, keep
):
    """A direct attempt from the given shape, then (if it fails) load continuation like the
    core (lambda from ``lam0`` + 0.25, doubled on success, halved on failure; the given shape
    is the equilibrium at ``lam0``), with or without the rims. A failed attempt, or a
    converged one with a gap that is not finite, is retried from the last converged level
    (its shape, and a fresh shooting Jacobian) with half the step, at most ``ROD_MAX_CUTS``
    times in a row (``ROD_MAX_ATTEMPTS`` attempts in all).
    ``keep`` = (R, p, lam (1,)): without the rims, the last converged level whose rim gaps are
    all >= 0 (the rims' equilibrium too, up to that load) is copied there, and the load path
    stops at the first converged level with a gap < 0 (NO_EQUILIBRIUM_ON_LOAD_PATH: the rims
    take over from ``keep``). An attempt along the load path stops after
    ``ROD_STEP_MAX_ITER`` outer iterations (the direct attempt after max_iter), with the
    rims also once it has taken ``ROD_RIMS_STEP_MAX_PASSES`` shooting passes; with
    ``continuation``, every attempt (the direct one too) also through a neighbour
    (``ROD_STEP_MAX_THROUGH``, the direct one ``ROD_DIRECT_MAX_THROUGH``, rims off) and at a
    standstill. Returns
    (status, Newton steps, residual, load fraction)."""
    ext_ring, ext_local, ext_force, ext_xi = ext
    R_ring = shape[0]
    p_ring = shape[1]
    rim = shape[5]
    R0 = R_ring.copy()
    p0 = p_ring.copy()
    # with continuation to fall back on, the direct attempt too is abandoned through a
    # neighbour or at a standstill (ROD_DIRECT_MAX_THROUGH; its max_iter is kept)
    direct_opts = (
        opts[0],
        opts[1],
        opts[2],
        opts[3],
        np.int64(ROD_DIRECT_MAX_THROUGH if continuation else 0),
        opts[5],
    )
    status, total, res = iterate(
        tensions, friction, ext, rod, routing, direct_opts, shape, cable, jac, rims
    )
    if status == CONVERGED or not continuation:
        return status, total, res, 1.0
    R_ok = R0
    p_ok = p0
    t_s = tensions.copy()
    f_s = ext_force.copy()
    lam = lam0
    step = min(CONTINUATION_FIRST_STEP, 1.0 - lam0)
    lam_try = 0.0
    cuts = 0
    # a load step's attempt stops after ROD_STEP_MAX_ITER outer iterations: one that has not
    # converged by then is cut back (a smaller step) rather than run to max_iter; without the
    # rims, also after ROD_STEP_MAX_THROUGH iterations with a notch far through its neighbour
    # (int64, not the literal: one signature of iterate for both attempts)
    step_opts = (
        opts[0],
        min(opts[1], ROD_STEP_MAX_ITER),
        opts[2],
        opts[3],
        np.int64(ROD_STEP_MAX_THROUGH),
        np.int64(ROD_RIMS_STEP_MAX_PASSES if rims else 0),
    )
    for _ in range(ROD_MAX_ATTEMPTS):
        lam_try = min(1.0, lam + step)
        scale_loads(lam_try, tensions, ext_force, t_s, f_s)
        copy_into(R_ring, R_ok)
        copy_into(p_ring, p_ok)
        status, it, res = iterate(
            t_s,
            friction,
            (ext_ring, ext_local, f_s, ext_xi),
            rod,
            routing,
            step_opts,
            shape,
            cable,
            jac,
            rims,
        )
        total += it
        ok = status == CONVERGED and bool(np.all(np.isfinite(rim[:, 1])))
        if ok:
            cuts = 0
            if lam_try == 1.0:
                return status, total, res, 1.0
            R_ok = R_ring.copy()
            p_ok = p_ring.copy()
            if not rims and not np.all(rim[:, 1] >= 0.0):
                # a notch through its neighbour: the rims carry load from here on, and the
                # rims-free path beyond this level is not needed (phase 3 of solve_element
                # resumes from the level in ``keep``)
                return NO_EQUILIBRIUM_ON_LOAD_PATH, total, res, lam_try
            if not rims and np.all(rim[:, 1] >= 0.0):
                copy_into(keep[0], R_ring)
                copy_into(keep[1], p_ring)
                keep[2][0] = lam_try
        else:
            cuts += 1
            if cuts > ROD_MAX_CUTS:
                break
            # the next try from the last converged level: its shape (set at the top of the
            # loop) and a fresh Jacobian, not the one a failed attempt left
            jac[0][0] = 0
        lam, step = next_load_step(lam, lam_try, step, ok)
    return NO_EQUILIBRIUM_ON_LOAD_PATH, total, res, lam


@njit(cache=True, error_model="numpy", inline="always")
def solve_element(tensions, friction, ext, rod, routing, opts, continuation, shape, cable, jac):
    """One load case from the start shape in ``shape``, in up to three phases:

    1. the rims ignored (:func:`_solve_path`: direct, then load continuation up to the
       first converged level with a notch through its neighbour); if that ends with every rim
       gap >= 0 (converged or not; a NaN gap is not open) it is the answer: the rims carry
       nothing;
    2. if it converged at the full load with a notch through its neighbour: the rims on,
       from that shape;
    3. if that fails too, or phase 1 failed or stopped at a closure: the rims on, from the last load level
       of phase 1 whose notches were all open (the rims' equilibrium too, up to that load;
       the start shape at lambda = 0 if there is none), direct and then load continuation
       from that level.

    Returns (status, Newton steps, residual, load fraction, rims from) of the last phase
    (Newton steps summed; rims from: the load fraction whose shape the rims-on solve started
    from, 1.0 for phase 2, the level of ``keep`` for phase 3, NaN when the rims never came
    on): the status is NO_EQUILIBRIUM_ON_LOAD_PATH, with the last converged lambda (< 1),
    when continuation does not reach the full load. ``jac`` = (jac_state (3,), J (6, 6)): the
    shooting Jacobian, reused from the caller when jac_state[0] > 0 and handed back across
    the phases (see :func:`ccrobot.baselines._rod_kernel.iterate`).

    Why the phases: a solve with the rims on from a distant start (straight, the last load
    level) goes through iterates far from equilibrium, bent back and forth well beyond any
    closure; their contacts switch on and off through those transients and the outer fixed
    point can stall (`single`, C1 = 12 N: no equilibrium on the load path from straight with
    the rims on; with the phases it converges). From a shape near the rims-free equilibrium
    the contacts that close are the ones the answer has, and a case whose notches all stay
    open is solved exactly as without rims (also when it fails: the same status and state).
    Phase 3 resumes the load path where phase 1 last had every notch open: from straight
    (lambda = 0) the rims-on continuation stalled while notches closed one after the other
    (`single`, C1 = 16-24 N, status 6), and phase 2 can fail from a shape whose notches are
    far through each other (0.55 mm at 19 N). Each closure along the resumed path can cost
    a few halvings of the load step, so the continuation bounds the cuts in a row, not the
    attempts in all (24 in all ended 19 N at status 6, by the shared kernels' rounding).
    """
    R_ring = shape[0]
    p_ring = shape[1]
    rim = shape[5]
    # the start shape, replaced by the last rims-free level with every notch open
    keep = (R_ring.copy(), p_ring.copy(), np.zeros(1))
    rims = _RIMS[0]
    total = 0
    # one call site of _solve_path for both phases (1: rims off, 3: on): it is inlined once
    for phase in range(2):
        status, steps, res, lam = _solve_path(
            tensions,
            friction,
            ext,
            rod,
            routing,
            opts,
            continuation,
            shape,
            cable,
            jac,
            rims,
            keep[2][0],
            keep,
        )
        total += steps
        if phase == 1:
            break
        # every gap >= 0 (a NaN gap, from a failed pass, is not known to be open)
        open_notches = bool(np.all(rim[:, 1] >= 0.0))
        if open_notches:
            return status, total, res, lam, np.nan
        rims = _RIMS[1]
        if status == CONVERGED:
            status, steps, res = iterate(
                tensions, friction, ext, rod, routing, opts, shape, cable, jac, rims
            )
            total += steps
            if status == CONVERGED:
                return status, total, res, 1.0, 1.0
        copy_into(R_ring, keep[0])
        copy_into(p_ring, keep[1])
    return status, total, res, lam, keep[2][0]


@njit(cache=True, error_model="numpy")
def solve_batch(
    loads, rod, routing, opts, continuation, shapes, cables, jacs, codes, resid, fraction, rims_from
):
    """Every case of a batch in this thread; per-case arrays have a leading axis B.
    ``loads`` = (tensions, unloading, memory (B,) bool, T_prev (B, nc, J) previous span
    tensions, ext_ring, ext_local, ext_force, ext_xi).
    ``jacs`` = (J (B, 6, 6), usable (B,) int): shooting Jacobians in and out; ``codes``
    (B, 4): status, Newton steps, forward-difference Jacobians, shooting passes;
    ``rims_from`` (B,): the load fraction the rims-on phase started from (NaN: none ran)."""
    J_b, J_ok = jacs
    jac_state = np.zeros(3, dtype=np.int64)
    tensions, unloading, memory, T_prev, ext_ring, ext_local, ext_force, ext_xi = loads
    nc, Jn = T_prev.shape[1], T_prev.shape[2]
    S_span = np.empty((nc, Jn))
    dphi = np.empty(Jn)
    T_out = np.empty(Jn)
    R_ring, p_ring, x, kmax, nm_tip, rim = shapes
    P_node, u_span, L_span, T_span = cables
    for b in range(tensions.shape[0]):
        jac_state[0] = J_ok[b]
        jac_state[1] = 0
        jac_state[2] = 0
        st, it, res, lam, lam_rims = solve_element(
            tensions[b],
            (unloading[b], memory[b], T_prev[b], S_span, dphi, T_out),
            (ext_ring[b], ext_local[b], ext_force[b], ext_xi[b]),
            rod,
            routing,
            opts,
            continuation,
            (R_ring[b], p_ring[b], x[b], kmax[b], nm_tip[b], rim[b]),
            (P_node[b], u_span[b], L_span[b], T_span[b]),
            (jac_state, J_b[b]),
        )
        codes[b, 0] = st
        codes[b, 1] = it
        codes[b, 2] = jac_state[1]
        codes[b, 3] = jac_state[2]
        J_ok[b] = jac_state[0]
        resid[b] = res
        fraction[b] = lam
        rims_from[b] = lam_rims
