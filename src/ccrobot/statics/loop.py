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
from ccrobot.beams.tbcm import beam_response
from ccrobot.kinematics import (
    transform_from_beam_deflection,
    transform_from_rotation_z,
    transform_from_translation,
)
from ccrobot.numerics import CONTINUATION_FIRST_STEP, CONTINUATION_MAX_STEPS, next_load_step
from ccrobot.statics.loads import external_loads, validate_tensions
from ccrobot.statics.model import B_ALPHA, B_B, B_DL, B_E, B_EI, B_H, B_PHI, B_W, ModelArrays
from ccrobot.statics.status import Status

_beam_response = beam_response.py_func
_secant_stiffness = secant_stiffness.py_func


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


def iteration_map(model: ModelArrays, x: np.ndarray, tensions: np.ndarray, unloading: bool,
                  ext_ring: np.ndarray, ext_local: np.ndarray, ext_force: np.ndarray,
                  mu: float, variant: int) -> tuple[np.ndarray, bool]:
    """g(x) for one load case, beam by beam, and whether a beam was past buckling."""
    T_ring, T_bend, P_tip = ring_frames(model, x)
    # Algorithm 1, lines 4-6: cable nodes, deflection angles, capstan friction
    spans = []
    for a in range(model.node_ring.shape[0]):
        pts = [(T_ring[model.node_ring[a, j]] @ np.r_[model.node_local[a, j], 1.0])[:3]
               for j in range(model.n_nodes[a])]
        incoming = np.array([0.0, 0.0, 1.0])
        S = 0.0
        cable = []
        for j in range(len(pts) - 1):
            u = (pts[j + 1] - pts[j]) / np.linalg.norm(pts[j + 1] - pts[j])
            S += math.atan2(np.linalg.norm(np.cross(incoming, u)), incoming @ u)
            T = tensions[a] * math.exp((1.0 if unloading else -1.0) * mu * S)
            cable.append((pts[j], u, T))
            incoming = u
        spans.append(cable)
    # lines 7-11: cut-section loads of every beam, in its bending frame
    x_new = np.empty_like(x)
    buckled = False
    mat = model.material
    for i in range(model.n_beams):
        F = np.zeros(3)
        M = np.zeros(3)
        for a, cable in enumerate(spans):
            j = model.cross[a, i]
            if j >= 0:
                point, u, T = cable[j]
                F += -T * u
                M += np.cross(point - P_tip[i], -T * u)
        for e in range(ext_ring.shape[0]):
            k = ext_ring[e]
            if k > i:
                q = (T_ring[k] @ np.r_[ext_local[e], 1.0])[:3]
                F += ext_force[e]
                M += np.cross(q - P_tip[i], ext_force[e])
        R = T_bend[i][:3, :3]
        F_local, M_local = R.T @ F, R.T @ M
        Fr, Fz, Mb = F_local[0], F_local[2], M_local[1]
        # line 12: the beam's deformation (material secant stiffness at the mean moment)
        h = model.beam[i, B_H]
        EI = _secant_stiffness(Mb + 0.5 * h * Fr, mat[1], mat[2], mat[3], model.beam[i, B_B],
                               model.beam[i, B_W], int(mat[0]))
        f, p, m = Fr * h * h / EI, Fz * h * h / EI, Mb * h / EI
        ea = model.beam[i, B_E] * EI / model.beam[i, B_EI]
        y, th, xa, ok = _beam_response(f, p, m, ea, model.beam[i, B_PHI], variant)
        halvings = 0
        while not ok and halvings < 60:  # safeguarded step for a buckling iterate
            buckled = True
            p *= 0.5
            halvings += 1
            y, th, xa, ok = _beam_response(f, p, m, ea, model.beam[i, B_PHI], variant)
        x_new[i] = (y * h, h * (1.0 + xa), th)
    return x_new, buckled


def solve_loop(model: ModelArrays, tensions: np.ndarray, unloading: bool, ext_ring: np.ndarray,
               ext_local: np.ndarray, ext_force: np.ndarray, x0: np.ndarray, mu: float,
               variant: int, tol: float, max_iter: int, anderson: int, max_beam_angle: float,
               continuation: bool) -> tuple[np.ndarray, Status, int, float]:
    """Solve one load case; returns (state (N, 3), status, iterations, load_fraction).

    A direct attempt, then (if it fails and ``continuation``) load stepping exactly as the
    compiled kernel does it (:func:`ccrobot.statics._kernel.solve_one`).
    """
    args = (model, unloading, ext_ring, ext_local, mu, variant, tol, max_iter, anderson,
            max_beam_angle)
    x, status, total = _iterate(x0, tensions, ext_force, *args)
    if status in (Status.CONVERGED, Status.NON_FINITE) or not continuation:
        return x, status, total, 1.0
    x_ok, lam, step = x0, 0.0, CONTINUATION_FIRST_STEP
    for _ in range(CONTINUATION_MAX_STEPS):
        lam_try = min(1.0, lam + step)
        x, status, it = _iterate(x_ok, lam_try * tensions, lam_try * ext_force, *args)
        total += it
        if status == Status.CONVERGED:
            if lam_try == 1.0:
                return x, status, total, 1.0
            x_ok = x
        lam, step = next_load_step.py_func(lam, lam_try, step, status == Status.CONVERGED)
    return x, Status.NO_EQUILIBRIUM_ON_LOAD_PATH, total, lam


def _iterate(x0, tensions, ext_force, model, unloading, ext_ring, ext_local, mu, variant, tol,
             max_iter, anderson, max_beam_angle):
    """Anderson-accelerated fixed-point iteration (same steps and exits as the kernel's)."""
    h = model.beam[:, B_H]
    scale = np.stack([1 / h, 1 / h, np.ones_like(h)], axis=1)
    x = x0.copy()
    hist_f: list[np.ndarray] = []
    hist_g: list[np.ndarray] = []
    f_prev = g_prev = None
    best = math.inf
    for it in range(1, max_iter + 1):
        gx, buckled = iteration_map(model, x, tensions, unloading, ext_ring, ext_local,
                                    ext_force, mu, variant)
        d = np.abs(gx - x) * scale
        if not np.all(np.isfinite(d)):
            return x, Status.NON_FINITE, it
        res = float(d.max())
        if res < tol:
            return x, Status.BUCKLED if buckled else Status.CONVERGED, it
        if res > 1e6 * max(best, tol):
            return x, Status.DIVERGED, it
        if np.any(np.abs(x[:, 2]) > max_beam_angle):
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
                    x0=None):
    """``ccrobot.solve(..., method="loop")``: every load case of a batch by
    :func:`solve_loop` with ``solver``'s robot and options, the outputs then evaluated at
    each returned state by the compiled kernel (:meth:`~ccrobot.statics.Solver.evaluate`)
    and the loop's status, iterations and load fraction put in."""
    model = solver.model
    opts = solver.options
    t = validate_tensions(tensions)
    batch_shape = t.shape[:-1]
    B = math.prod(batch_shape)
    tb = t.reshape(B, -1)
    unl = np.broadcast_to(np.asarray(unloading, dtype=bool), batch_shape).reshape(B)
    ext = external_loads(solver.robot, model, batch_shape, contacts, tip_force)
    ext_b = [np.broadcast_to(e, (B, *e.shape[1:])) for e in ext]
    x_b = np.broadcast_to(solver._initial_state(x0, batch_shape), (B, model.n_beams, 3))
    states = np.empty((B, model.n_beams, 3))
    codes = np.empty(B, dtype=np.int64)
    its = np.empty(B, dtype=np.int64)
    fractions = np.empty(B)
    variant = solver.variant
    for b in range(B):
        states[b], codes[b], its[b], fractions[b] = solve_loop(
            model, tb[b], bool(unl[b]), ext_b[0][b].astype(np.int64), ext_b[1][b], ext_b[2][b],
            x_b[b], model.mu, variant, opts["tol"], opts["max_iter"], opts["anderson"],
            opts["max_beam_angle"], opts["continuation"])
    result = solver.evaluate(states.reshape(*batch_shape, model.n_beams, 3), tensions,
                             contacts=contacts, tip_force=tip_force, unloading=unloading)
    result.status[...] = codes.reshape(batch_shape)
    result.iterations[...] = its.reshape(batch_shape)
    result.load_fraction[...] = fractions.reshape(batch_shape)
    result.info["method"] = "loop"
    return result
