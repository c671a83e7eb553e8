"""The per-beam reference version of Algorithm 1 (the paper's "NG", non-grouped solve).

Plain Python and NumPy, one beam at a time, written to be read next to the paper: each step
of the loop below is one line of Algorithm 1. It solves the same fixed point as the compiled
group-parallel kernel (:mod:`ccrobot.statics._kernel`) with the same Anderson acceleration
(here through ``numpy.linalg.lstsq``), the same load continuation and the same
:class:`~ccrobot.statics.Status` codes, and the tests require both to agree to 1e-9 m / rad.
It is ~1000x slower and exists as an independent check and as the speed baseline.
"""

from __future__ import annotations

import math

import numpy as np

from ccrobot.beams.material import secant_stiffness
from ccrobot.beams.moment import mean_bending_moment
from ccrobot.beams.tbcm import (
    VARIANT_BCM,
    VARIANT_EB,
    beam_coefficients,
    response_from_coefficients,
)
from ccrobot.cables.friction import spans_with_memory
from ccrobot.kinematics import (
    transform_from_beam_deflection,
    transform_from_rotation_z,
    transform_from_translation,
)
from ccrobot.numerics import CONTINUATION_FIRST_STEP, continuation_stops, next_load_step
from ccrobot.statics._contact import NEAR_CLOSED
from ccrobot.statics.loads import external_load_slots, validate_tensions
from ccrobot.statics.model import (
    B_ALPHA,
    B_B,
    B_DL,
    B_E,
    B_EI,
    B_GAP,
    B_H,
    B_PHI,
    B_RIM,
    B_W,
    ModelArrays,
)
from ccrobot.statics.status import Status

_secant_stiffness = secant_stiffness.py_func
_mean_bending_moment = mean_bending_moment.py_func
_spans_with_memory = spans_with_memory.py_func
_beam_coefficients = beam_coefficients.py_func
_response_from_coefficients = response_from_coefficients.py_func


def _beam_response(f, p, m, e, phi, variant):
    """:func:`ccrobot.beams.tbcm.beam_response` in plain Python (its callees' ``py_func``)."""
    return _response_from_coefficients(_beam_coefficients(phi, variant), f, p, m, e)


def ring_frames(model: ModelArrays, x: np.ndarray) -> tuple[list, list, list]:
    """Ring frames T_ring[k] (k = 0..N), bending frames T_B[i] (beam base, shifted back by the
    root length) and beam tip load points, for the state x (N, 3). (Algorithm 1, line 3.)"""
    T_ring = [np.eye(4)]
    T_bend = []
    P_tip = []
    for i in range(model.n_beams):
        alpha, dL = model.beam[i, B_ALPHA], model.beam[i, B_DL]
        T_B = (T_ring[i] @ model.ring_pre[i] @ transform_from_rotation_z(alpha)
               @ transform_from_translation(z=-dL))
        T_tip = T_B @ transform_from_beam_deflection(x[i, 0], x[i, 1], x[i, 2])
        T_bend.append(T_B)
        P_tip.append(T_tip[:3, 3])
        T_ring.append(T_tip @ transform_from_translation(z=-dL)
                      @ transform_from_rotation_z(-alpha))
    return T_ring, T_bend, P_tip


def contact_point(model: ModelArrays, T_ring: list, T_bend: list, x: np.ndarray, k: int,
                  local: np.ndarray, xi: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, c): a load slot's point in the base frame and its section's centreline point.
    ``xi == 0``: fixed in ring k; else on beam k at fraction xi: on the cubic Hermite
    centreline between the beam's end faces (docs/model.md section 3), plus ``local`` turned
    with the section."""
    if xi == 0.0:
        q = (T_ring[k] @ np.r_[local, 1.0])[:3]
        return q, q
    r_t, z_t, th_t = x[k]
    dL = model.beam[k, B_DL]
    d_r = r_t - dL * math.sin(th_t)
    d_z = z_t - dL * math.cos(th_t) - dL
    r = d_r * (3 * xi**2 - 2 * xi**3) + d_z * th_t * (xi**3 - xi**2)
    z = dL + xi * d_z
    th = th_t * (3 * xi**2 - 2 * xi) + 6 * xi * (1 - xi) * d_r / d_z
    section = T_bend[k] @ transform_from_beam_deflection(r, z, th)
    return (section @ np.r_[local, 1.0])[:3], section[:3, 3]


def contact_tip_load(model: ModelArrays, variant: int, R: np.ndarray, P_tip: np.ndarray,
                     i: int, q: np.ndarray, c: np.ndarray, force: np.ndarray,
                     xi: float) -> np.ndarray:
    """(F_r, F_z, M) a force at fraction xi of beam i adds to its tip load (bending frame):
    the work-consistent tip load of the linear Timoshenko beam (exact tip response) plus the
    geometric part of the exact moment arm times the shape function 3 xi^2 - 2 xi^3."""
    h = model.beam[i, B_H]
    Fr, _, Fz = R.T @ force
    Mc = (R.T @ np.cross(q - c, force))[1]
    Mtip = (R.T @ np.cross(q - P_tip, force))[1]
    phi = 0.0 if variant in (VARIANT_BCM, VARIANT_EB) else model.beam[i, B_PHI]
    g = _beam_coefficients(phi, variant)
    G = np.array([[g[0], g[1]], [g[1], g[2]]])
    f, m = Fr * h * h, Mc * h  # normalised with EI = 1
    y = f * (xi**2 * (3 - xi) / 6 + phi / 12 * xi) + m * xi * (1 - xi / 2)
    th = f * xi**2 / 2 + m * xi
    f_eq, m_eq = G @ [y, th]
    w = 3 * xi**2 - 2 * xi**3
    return np.array([f_eq / h**2, xi * Fz, m_eq / h + w * (Mtip - (Mc - Fr * h * (1 - xi)))])


def rim_gap(model: ModelArrays, i: int, z: float, th: float, side: float) -> float:
    """Axial gap [m] between the rims at the two ends of beam i, on rim ``side`` (+1: the
    bending frame's +x), for the beam tip height z and rotation th."""
    b = model.beam[i]
    dL = b[B_DL]
    return z - side * b[B_RIM] * math.sin(th) - dL * math.cos(th) - dL - (b[B_H] - 2 * dL) + b[B_GAP]


def beam_with_rims(model: ModelArrays, i: int, load: np.ndarray, state: np.ndarray,
                   variant: int) -> tuple[np.ndarray, bool, bool, float]:
    """The response (r, z, theta) of beam i to its tip load (F_r, F_z, M) with its notch's
    rims as a unilateral contact, the rim lever arm and the mean moment's arms at ``state``
    (r, z, theta); returns (response, buckled, rim_failed, rim force N)."""
    th_state = state[2]
    b = model.beam[i]
    mat = model.material
    h = b[B_H]

    def response(N: float, side: float):
        Fr = load[0]
        Fz = load[1] + N
        Mb = load[2] - (side * b[B_RIM] * math.cos(th_state) - b[B_DL] * math.sin(th_state)) * N
        EI = _secant_stiffness(_mean_bending_moment(Fr, Fz, Mb, *state), mat[1], mat[2], mat[3],
                               b[B_B], b[B_W], int(mat[0]))
        f, p, m = Fr * h * h / EI, Fz * h * h / EI, Mb * h / EI
        ea = b[B_E] * EI / b[B_EI]
        y, th, xa, ok = _beam_response(f, p, m, ea, b[B_PHI], variant)
        return (f, p, m, ea), (y, th, xa), ok

    def rim_force(side: float, gap: float):
        """(response, failed, N): the rim force holding the gap at 0 from the gap at N = 0;
        the same bracket and Illinois steps as the compiled kernel
        (ccrobot.statics._contact._rim_force)."""

        def g(N: float) -> float:
            _, (y_, th_, xa_), ok_ = response(N, side)
            return rim_gap(model, i, h * (1 + xa_), th_, side) if ok_ else math.nan

        n_lo, g_lo = 0.0, gap
        n_hi = -gap * model_ei(model, i, load, state) / (b[B_RIM] ** 2 * h)
        y = th = xa = 0.0
        for _ in range(60):
            _, (y, th, xa), ok_hi = response(n_hi, side)
            g_hi = rim_gap(model, i, h * (1 + xa), th, side) if ok_hi else math.nan
            valid = ok_hi and abs(th) <= math.pi / 2  # past pi/2: outside the beam model
            if (not ok_hi and load[1] + n_hi > 0) or (ok_hi and not valid and side * th < 0):
                # that far open, or no response under a large tension: the root lies below
                n_hi = 0.5 * (n_lo + n_hi)
                g_hi = math.nan
                continue
            if valid and g_hi >= 0:
                break
            if valid:
                n_lo, g_lo = n_hi, g_hi
            n_hi *= 2
        if not g_hi >= 0:
            return np.array([y * h, h * (1 + xa), th]), True, 0.0
        keep, n = 0, n_hi
        failed = True
        for _ in range(100):
            n = n_hi - g_hi * (n_hi - n_lo) / (g_hi - g_lo)
            gn = g(n)
            if math.isnan(gn):
                if load[1] + n >= 0:
                    break
                n_lo = n  # the web buckles at this N: the root lies above (as the kernel)
                continue
            if abs(gn) < 1e-13 * h:
                failed = False
                break
            if gn > 0:
                n_hi, g_hi = n, gn
                if keep == 1:
                    g_lo *= 0.5
                keep = 1
            else:
                n_lo, g_lo = n, gn
                if keep == -1:
                    g_hi *= 0.5
                keep = -1
        _, (y, th, xa), _ = response(n, side)
        return np.array([y * h, h * (1 + xa), th]), failed, n

    nrm, (y, th, xa), ok = response(0.0, 1.0)
    if not ok:
        # the open beam buckles: with its notch (nearly) closed in the state, the rims share
        # the compression (gap -notch_gap at N = 0, a placeholder); else a safeguarded step
        side = 1.0 if th_state >= 0 else -1.0
        if th_state != 0 and (rim_gap(model, i, state[1], th_state, side)
                              <= NEAR_CLOSED * b[B_GAP]):
            resp, failed, n = rim_force(side, -b[B_GAP])
            if not failed:
                return resp, False, False, n
        f, p, m, ea = nrm
        for _ in range(60):
            p *= 0.5
            y, th, xa, ok = _beam_response(f, p, m, ea, b[B_PHI], variant)
            if ok:
                break
        return np.array([y * h, h * (1 + xa), th]), True, False, 0.0
    side = 1.0 if th >= 0 else -1.0
    gap = rim_gap(model, i, h * (1 + xa), th, side)
    if not gap < 0:  # open, or not finite (reported as NON_FINITE)
        return np.array([y * h, h * (1 + xa), th]), False, False, 0.0
    resp, failed, n = rim_force(side, gap)
    return resp, False, failed, n


def model_ei(model: ModelArrays, i: int, load: np.ndarray, state: np.ndarray) -> float:
    """Secant EI of beam i at its tip load and state (the rim-force bracket's first guess)."""
    b = model.beam[i]
    mat = model.material
    return _secant_stiffness(_mean_bending_moment(load[0], load[1], load[2], *state), mat[1],
                             mat[2], mat[3], b[B_B], b[B_W], int(mat[0]))


def iteration_map(model: ModelArrays, x: np.ndarray, tensions: np.ndarray, friction: tuple,
                  ext: tuple, variant: int) -> tuple[np.ndarray, bool, bool]:
    """g(x) for one load case, beam by beam; whether a beam was past buckling, and whether a
    notch's rims could not be held at zero gap. ``friction`` is (unloading, T_prev or None:
    memory), ``ext`` (ext_ring, ext_local, ext_force, ext_xi)."""
    unloading, T_prev = friction
    ext_ring, ext_local, ext_force, ext_xi = ext
    mu = model.mu
    T_ring, T_bend, P_tip = ring_frames(model, x)
    # Algorithm 1, lines 4-6: cable nodes, deflection angles, capstan friction
    spans = []
    for a in range(model.node_ring.shape[0]):
        pts = [(T_ring[model.node_ring[a, j]] @ np.r_[model.node_local[a, j], 1.0])[:3]
               for j in range(model.n_nodes[a])]
        incoming = np.array([0.0, 0.0, 1.0])
        S = 0.0
        cable = []
        dphi = []
        for j in range(len(pts) - 1):
            u = (pts[j + 1] - pts[j]) / np.linalg.norm(pts[j + 1] - pts[j])
            d = math.atan2(np.linalg.norm(np.cross(incoming, u)), incoming @ u)
            S += d
            dphi.append(d)
            T = tensions[a] * math.exp((1.0 if unloading else -1.0) * mu * S)
            cable.append([pts[j], u, T])
            incoming = u
        if T_prev is not None:  # friction with memory
            T_mem = np.empty(len(dphi))
            _spans_with_memory(tensions[a], np.array(dphi), T_prev[a, :len(dphi)], mu, T_mem)
            for j, span in enumerate(cable):
                span[2] = T_mem[j]
        spans.append(cable)
    points = [contact_point(model, T_ring, T_bend, x, ext_ring[e], ext_local[e], ext_xi[e])
              if ext_ring[e] >= 0 else (None, None) for e in range(ext_ring.shape[0])]
    # lines 7-11: cut-section loads of every beam, in its bending frame
    x_new = np.empty_like(x)
    buckled = rim_failed = False
    for i in range(model.n_beams):
        F = np.zeros(3)
        M = np.zeros(3)
        for a, cable in enumerate(spans):
            j = model.cross[a, i]
            if j >= 0:
                point, u, T = cable[j]
                F += -T * u
                M += np.cross(point - P_tip[i], -T * u)
        R = T_bend[i][:3, :3]
        extra = np.zeros(3)
        for e in range(ext_ring.shape[0]):
            k = ext_ring[e]
            q, c = points[e]
            if ext_xi[e] > 0:  # on beam k
                if k == i:
                    extra += contact_tip_load(model, variant, R, P_tip[i], i, q, c,
                                              ext_force[e], ext_xi[e])
                    continue
                k += 1
            if k > i:
                F += ext_force[e]
                M += np.cross(q - P_tip[i], ext_force[e])
        F_local, M_local = R.T @ F, R.T @ M
        load = np.array([F_local[0], F_local[2], M_local[1]]) + extra
        # line 12: the beam's deformation (material secant stiffness at the mean moment),
        # with the rims of its notch
        x_new[i], b_flag, r_flag, _ = beam_with_rims(model, i, load, x[i], variant)
        buckled |= b_flag
        rim_failed |= r_flag
    return x_new, buckled, rim_failed


def solve_loop(model: ModelArrays, tensions: np.ndarray, friction: tuple, ext: tuple,
               x0: np.ndarray, variant: int, options: dict) -> tuple[np.ndarray, Status, int, float]:
    """Solve one load case; returns (state (N, 3), status, iterations, load_fraction).

    ``friction`` is (unloading, T_prev or None), ``ext`` (ext_ring, ext_local, ext_force,
    ext_xi), ``options`` the Solver's. A direct attempt, then (if it fails and
    ``continuation``, and without memory) load stepping exactly as the compiled kernel does
    it (:func:`ccrobot.statics._kernel.solve_one`).
    """
    ext_ring, ext_local, ext_force, ext_xi = ext
    x, status, total = _iterate(x0, tensions, ext_force, model, friction, ext, variant, options)
    if status in (Status.CONVERGED, Status.NON_FINITE):
        return x, status, total, 1.0
    if friction[1] is not None:
        return x, Status.FRICTION_RUNAWAY, total, 1.0
    if not options["continuation"]:
        return x, status, total, 1.0
    x_ok, lam, step = x0, 0.0, CONTINUATION_FIRST_STEP
    cuts = attempts = 0
    while not continuation_stops.py_func(step, cuts, attempts):
        attempts += 1
        lam_try = min(1.0, lam + step)
        x, status, it = _iterate(x_ok, lam_try * tensions, lam_try * ext_force, model, friction,
                                 ext, variant, options)
        total += it
        if status == Status.CONVERGED:
            if lam_try == 1.0:
                return x, status, total, 1.0
            x_ok, cuts = x, 0
        else:
            cuts += 1
        lam, step = next_load_step.py_func(lam, lam_try, step, status == Status.CONVERGED)
    return x, Status.NO_EQUILIBRIUM_ON_LOAD_PATH, total, lam


def _iterate(x0, tensions, ext_force, model, friction, ext, variant, options):
    """Anderson-accelerated fixed-point iteration (same steps and exits as the kernel's)."""
    tol, max_iter, anderson = options["tol"], options["max_iter"], options["anderson"]
    ext = (ext[0], ext[1], ext_force, ext[3])
    h = model.beam[:, B_H]
    scale = np.stack([1 / h, 1 / h, np.ones_like(h)], axis=1)
    x = x0.copy()
    hist_f: list[np.ndarray] = []
    hist_g: list[np.ndarray] = []
    f_prev = g_prev = None
    best = math.inf
    for it in range(1, max_iter + 1):
        gx, buckled, rim_failed = iteration_map(model, x, tensions, friction, ext, variant)
        d = np.abs(gx - x) * scale
        if not np.all(np.isfinite(d)):
            return x, Status.NON_FINITE, it
        res = float(d.max())
        if res < tol:
            if buckled:
                return x, Status.BUCKLED, it
            return x, Status.RIM_CONTACT_FAILED if rim_failed else Status.CONVERGED, it
        if res > 1e6 * max(best, tol):
            return x, Status.DIVERGED, it
        if np.any(np.abs(x[:, 2]) > options["max_beam_angle"]):
            return x, Status.BEAM_ANGLE_LIMIT, it
        if it == max_iter:
            return x, Status.MAX_ITERATIONS, it
        if anderson == 0:
            x = gx
        else:
            if res > 10.0 * best:
                hist_f, hist_g, f_prev = [], [], None
            xf, gf = (x * scale).ravel(), (gx * scale).ravel()
            f = gf - xf
            if f_prev is not None:
                hist_f = (hist_f + [f - f_prev])[-anderson:]
                hist_g = (hist_g + [gf - g_prev])[-anderson:]
            f_prev, g_prev = f, gf
            if hist_f:
                dF, dG = np.array(hist_f).T, np.array(hist_g).T
                gamma = np.linalg.lstsq(dF, f, rcond=None)[0]
                gf = gf - dG @ gamma
            x = gf.reshape(x.shape) / scale
        best = min(best, res)
    return x, Status.MAX_ITERATIONS, max_iter


def solve_with_loop(solver, tensions, *, contacts=None, tip_force=None, unloading=False,
                    x0=None, previous=None):
    """``ccrobot.solve(..., method="loop")``: every load case of a batch by
    :func:`solve_loop` with ``solver``'s robot and options, the outputs then evaluated at
    each returned state by the compiled kernel (:meth:`~ccrobot.statics.Solver.evaluate`)
    and the loop's status, iterations and load fraction put in."""
    model = solver.model
    t = validate_tensions(tensions)
    batch_shape = t.shape[:-1]
    B = math.prod(batch_shape)
    tb = t.reshape(B, -1)
    if np.asarray(unloading).dtype.kind != "b":
        raise ValueError(f"unloading = {unloading!r:.60}: must be True, False or an array of "
                         "bools")
    unl = np.broadcast_to(np.asarray(unloading, dtype=bool), batch_shape).reshape(B)
    ext = external_load_slots(solver.robot, model, batch_shape, contacts, tip_force)
    ext_b = [np.broadcast_to(e, (B, *e.shape[1:])) for e in ext]
    T_prev = None
    if previous is not None:
        T_prev = np.broadcast_to(solver._previous_tensions(previous, batch_shape),
                                 (B, *model.node_ring.shape[:1], model.node_ring.shape[1] - 1))
        if x0 is None and hasattr(previous, "state"):
            x0 = previous.state
    x_b = np.broadcast_to(solver._initial_state(x0, batch_shape), (B, model.n_beams, 3))
    states = np.empty((B, model.n_beams, 3))
    codes = np.empty(B, dtype=np.int64)
    its = np.empty(B, dtype=np.int64)
    fractions = np.empty(B)
    for b in range(B):
        friction = (bool(unl[b]), None if T_prev is None else T_prev[b])
        ext_one = (ext_b[0][b].astype(np.int64), ext_b[1][b], ext_b[2][b], ext_b[3][b])
        states[b], codes[b], its[b], fractions[b] = solve_loop(
            model, tb[b], friction, ext_one, x_b[b], solver.variant, solver.options)
    result = solver.evaluate(states.reshape(*batch_shape, model.n_beams, 3), tensions,
                             contacts=contacts, tip_force=tip_force, unloading=unloading,
                             previous=previous)
    result.status[...] = codes.reshape(batch_shape)
    result.iterations[...] = its.reshape(batch_shape)
    result.load_fraction[...] = fractions.reshape(batch_shape)
    result.info["method"] = "loop"
    return result
