"""The iteration of the inverse statics: a damped Gauss-Newton (Levenberg-Marquardt) with a
trust radius on the eight tensions, each step a box-constrained QP (docs/control.md).

Per target and iteration: the pose residual r (tolerance units) and its Jacobian J (forward
differences, one batch solve of 8 cases warm-started at the iterate, with the friction memory;
Broyden rank-one updates after accepted steps, a fresh one after a rejected step), the step

    minimize  |J dT - r|^2 + lam |T + dT - T_floor|^2 + mu |dT|^2
    subject to  max(T_floor, T - Delta) <= T + dT <= min(T_limit, T + Delta)

and one solve at T + dT. The step is accepted when the solve converged, no beam exceeds the
strain limit and phi = 1/2 (|r|^2 + lam |T - T_floor|^2) fell; Delta doubles after a good step
(actual / predicted fall > 0.75) and halves after a poor or rejected one. All targets still
open share each batch solve.
"""

from __future__ import annotations

import functools
import math
import weakref

import numpy as np

from ccrobot.control.boxqp import solve_box_qp
from ccrobot.control.result import InverseStatus
from ccrobot.robot.description import N_CABLES

#: Forward-difference step of the inverse's Jacobian [N].
JACOBIAN_STEP = 1e-3
#: Smallest trust radius / step before the iteration stops as stationary [N].
MIN_STEP = 1e-6
#: The iteration stops as stationary (UNREACHABLE, or STRAIN_LIMIT when a step was refused
#: for the strain in that span) when phi fell by less than STALL_FALL of itself over the
#: last STALL_ITERATIONS iterations.
STALL_ITERATIONS = 6
STALL_FALL = 0.01
#: Initial trust radius [N].
START_RADIUS = 2.0
#: A memory budget for the inverse's internal batch solves (a 9-case batch is ~160 kB): the
#: solver then does not look up the available memory on every call.
_BUDGET = 2.0**30

# the status codes as plain ints (an IntEnum member lookup costs a microsecond each)
OK, UNREACHABLE, STRAIN_LIMIT = (
    int(InverseStatus.OK),
    int(InverseStatus.UNREACHABLE),
    int(InverseStatus.STRAIN_LIMIT),
)
NOT_CONVERGED, SOLVE_FAILED = int(InverseStatus.NOT_CONVERGED), int(InverseStatus.SOLVE_FAILED)

_copies: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def solver_copies(solver):
    """Two Solvers of ``solver``'s robot and options with a fixed memory budget: one with full
    output (the iterates: their span tensions are the next command's friction memory) and
    one without the memory-heavy outputs (the Jacobian columns need only the tip pose)."""
    pair = _copies.get(solver)
    if pair is None:
        make = type(solver)
        pair = _copies[solver] = (
            make(solver.robot, **solver.options, memory_budget=_BUDGET),
            make(solver.robot, **solver.options, full_output=False, memory_budget=_BUDGET),
        )
    return pair


def vee_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) [rad] of rotation matrices (..., 3, 3): R = exp([w]_x)
    (angle in [0, pi))."""
    c = np.clip((R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0) / 2.0, -1.0, 1.0)
    ang = np.arccos(c)
    v = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    s = np.sin(ang)
    k = np.where(s > 1e-9, ang / (2.0 * np.where(s > 1e-9, s, 1.0)), 0.5)
    return v * k[..., None]


@functools.lru_cache(maxsize=32)
def antagonistic_pairs(robot) -> np.ndarray:
    """(k, 2) 0-based cable indices a < b of the antagonistic pairs: cables that end in the same
    segment on opposite sides of the backbone (angles 180 deg apart)."""
    ang, seg = robot.cables.angles, robot.cables.end_segment
    pairs = []
    for a in range(N_CABLES):
        for b in range(a + 1, N_CABLES):
            d = math.remainder(ang[b] - ang[a] - math.pi, 2.0 * math.pi)
            if seg[a] == seg[b] and abs(d) < 1e-6:
                pairs.append((a, b))
    out = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    out.flags.writeable = False
    return out


def cotension_bounds(
    x: np.ndarray, T: np.ndarray, pairs: np.ndarray, lo: np.ndarray, lb: np.ndarray, ub: np.ndarray
) -> np.ndarray | None:
    """Upper bounds (8,) that keep the co-tension of every antagonistic pair (the tension both
    cables carry above their floor, min(x_a - lo_a, x_b - lo_b)) at most that of the iterate T
    (8,), for a step x (8,) that raised it: the cable of such a pair that ``x`` loads less
    gets the bound lo + (T's co-tension) (not below ``lb``); None where no pair's grew."""
    a, b = pairs[:, 0], pairs[:, 1]
    c_new = np.minimum(x[a] - lo[a], x[b] - lo[b])
    c_old = np.maximum(np.minimum(T[a] - lo[a], T[b] - lo[b]), 0.0)
    grew = c_new > c_old + 1e-12
    if not grew.any():
        return None
    s = np.where(x[a] <= x[b], a, b)[grew]
    ub = ub.copy()
    ub[s] = np.maximum(lb[s], np.minimum(ub[s], lo[s] + c_old[grew]))
    return ub


class Problem:
    """The batch of B targets: residuals in tolerance units and the forward solves.

    ``p`` (B, 3) [m], ``R`` (B, 3, 3) or None, ``lo``/``hi`` (8,) [N], ``memory`` (B, 8,
    J - 1) span tensions or None (loading friction), ``mask`` (3,) 1 for each targeted
    position axis; ``wp`` (3,) residual units per metre, ``wr`` per radian.
    """

    def __init__(self, solver, p, R, lo, hi, strain_limit, tol_mm, tol_deg, memory, mask=None):
        self.solver = solver
        self.full, self.light = solver_copies(solver)
        self.p, self.R = p, R
        self.lo, self.hi, self.strain_limit = lo, hi, strain_limit
        self.mask = np.ones(3) if mask is None else np.asarray(mask, dtype=float)
        self.wp = (1e3 / tol_mm) * self.mask  # (3,): 0 for an axis that is not targeted
        self.wr = 1.0 / math.radians(tol_deg)
        self.memory = memory
        self.m = 3 if R is None else 6
        self.pairs = antagonistic_pairs(solver.robot)

    def solve(self, idx, T, x0):
        """Full-output solves of targets ``idx`` at tensions T (k, 8) from states x0."""
        mem = None if self.memory is None else self.memory[idx]
        if T.shape[0] == 1:  # one case: the solver's single path, result of shape ()
            res = self.solver.solve(
                T[0], previous=None if mem is None else mem[0], x0=None if x0 is None else x0[0]
            )
            return (
                res,
                res.tip_pose[None],
                res.state[None],
                np.atleast_1d(res.converged),
                np.max(res.peak_strain, axis=-1, keepdims=True),
            )
        res = self.full.solve(T, previous=mem, x0=x0)
        return res, res.tip_pose, res.state, res.converged, np.max(res.peak_strain, axis=-1)

    def residual(self, tip_pose, idx):
        """r = target - pose in tolerance units (k, m) for tip poses (k, 4, 4)."""
        r = (self.p[idx] - tip_pose[:, :3, 3]) * self.wp
        if self.R is None:
            return r
        w = vee_log(np.einsum("kij,klj->kil", self.R[idx], tip_pose[:, :3, :3]))
        return np.concatenate([r, w * self.wr], axis=-1)

    def jacobian(self, idx, T, state, tip_pose):
        """Forward-difference Jacobian (k, m, 8) of the pose in tolerance units per newton at
        tensions T (k, 8) whose solution has ``state`` and ``tip_pose``; and (k,) whether
        every column's solve converged."""
        k = idx.size
        Tp = np.repeat(T[:, None, :], N_CABLES, axis=1)
        Tp[:, np.arange(N_CABLES), np.arange(N_CABLES)] += JACOBIAN_STEP
        x0 = np.repeat(state[:, None], N_CABLES, axis=1)
        mem = (
            None if self.memory is None else np.repeat(self.memory[idx][:, None], N_CABLES, axis=1)
        )
        rp = self.light.solve(
            Tp.reshape(k * N_CABLES, N_CABLES),
            previous=None if mem is None else mem.reshape(k * N_CABLES, *mem.shape[2:]),
            x0=x0.reshape(k * N_CABLES, *x0.shape[2:]),
        )
        P = rp.tip_pose.reshape(k, N_CABLES, 4, 4)
        dp = (P[..., :3, 3] - tip_pose[:, None, :3, 3]) * (self.wp / JACOBIAN_STEP)
        J = np.swapaxes(dp, -1, -2)
        if self.R is not None:
            W = np.einsum("kaij,klj->kail", P[..., :3, :3], tip_pose[:, :3, :3])
            w = vee_log(W) * (self.wr / JACOBIAN_STEP)
            J = np.concatenate([J, np.swapaxes(w, -1, -2)], axis=1)
        return J, rp.converged.reshape(k, N_CABLES).all(axis=1)

    def met(self, r: np.ndarray) -> np.ndarray:
        """(k,) the residuals (k, m) are within the tolerances."""
        if self.m == 3:
            return np.einsum("ki,ki->k", r, r) <= 1.0
        return (np.einsum("ki,ki->k", r[:, :3], r[:, :3]) <= 1.0) & (
            np.einsum("ki,ki->k", r[:, 3:], r[:, 3:]) <= 1.0
        )


def _model_fall(A, r, T, x, phi, lam, lo) -> float:
    """phi - (the linear model of phi at x): the fall the Jacobian A predicts for the step."""
    rl = r - A @ (x - T)
    return phi - 0.5 * (rl @ rl + lam * np.sum((x - lo) ** 2))


def iterate(prob: Problem, T: np.ndarray, state, max_iter: int, lam: float, start=None, jac=None):
    """Run the iteration from tensions T (B, 8) (and states (B, N, 3) or None); returns
    (T, states, status, iterations, solves, the last accepted result when B == 1 else None,
    the last Jacobian estimate (B, m, 8) in tolerance units per newton).

    ``start``: (result, tip poses (B, 4, 4), states, converged (B,)) of the forward solution
    at T when the caller has it (then it is not solved again); ``jac`` (B, m, 8): a Jacobian
    at (or near) T in tolerance units per newton, used until a step fails on it.
    """
    B = T.shape[0]
    T = T.copy()
    idx_all = np.arange(B)
    if start is None:
        res, tip, states, conv, _ = prob.solve(idx_all, T, state)
        solves = np.ones(B, dtype=np.int64)
    else:
        res, tip, states, conv = start
        solves = np.zeros(B, dtype=np.int64)
    if not conv.all() and state is not None:  # retry those from straight
        bad = np.flatnonzero(~conv)
        r2 = prob.solve(bad, T[bad], None)
        solves[bad] += 1
        tip, states, conv = tip.copy(), states.copy(), conv.copy()
        tip[bad], states[bad], conv[bad] = r2[1], r2[2], r2[3]
        res = r2[0] if B == 1 else None
    tip, states = tip.copy(), states.copy()
    status = np.full(B, -1, dtype=np.int64)
    status[~conv] = SOLVE_FAILED
    r = prob.residual(tip, idx_all)
    phi = 0.5 * (np.einsum("ki,ki->k", r, r) + lam * np.sum((T - prob.lo) ** 2, axis=1))
    Jac = np.zeros((B, prob.m, N_CABLES)) if jac is None else np.array(jac, dtype=float)
    have = np.full(B, jac is not None)  # Jac holds a usable Jacobian at T
    fresh = np.zeros(B, dtype=bool)  # ... computed at T (not a Broyden update)
    radius = np.full(B, START_RADIUS)
    mu = np.full(B, 1e-3)
    strain_hit = np.zeros(B, dtype=bool)
    iters = np.zeros(B, dtype=np.int64)
    history = np.full((STALL_ITERATIONS + 1, B), np.inf)  # phi at the last iterations
    strain_recent = np.zeros((STALL_ITERATIONS, B), dtype=bool)
    eye = np.eye(N_CABLES)
    for it in range(max_iter):
        status[(status < 0) & prob.met(r)] = OK
        act = np.flatnonzero(status < 0)
        if act.size == 0:
            break
        slot, s_slot = it % (STALL_ITERATIONS + 1), it % STALL_ITERATIONS  # ring buffers
        history[slot] = phi
        strain_recent[s_slot] = False
        oldest = history[(it + 1) % (STALL_ITERATIONS + 1), act]
        stalled = act[oldest - phi[act] < STALL_FALL * oldest]
        for b in stalled:  # phi fell < STALL_FALL over the last STALL_ITERATIONS iterations
            status[b] = STRAIN_LIMIT if strain_recent[:, b].any() else UNREACHABLE
        act = act[status[act] < 0]
        if act.size == 0:
            continue
        need = act[~have[act]]
        if need.size:
            Jn, good = prob.jacobian(need, T[need], states[need], tip[need])
            Jac[need], have[need], fresh[need] = Jn, good, True
            solves[need] += N_CABLES
            status[need[~good]] = SOLVE_FAILED  # a Jacobian column did not converge
            act = act[status[act] < 0]
            if act.size == 0:
                continue
        iters[act] += 1
        dT = np.zeros((act.size, N_CABLES))
        pred = np.zeros(act.size)
        for i, b in enumerate(act):
            A = Jac[b]
            H = A.T @ A + (lam + mu[b]) * eye
            g = A.T @ (r[b] + A @ T[b]) + lam * prob.lo + mu[b] * T[b]
            lb = np.maximum(prob.lo, T[b] - radius[b])
            ub = np.minimum(prob.hi, T[b] + radius[b])
            x = solve_box_qp(H, g, lb, ub)
            fall = _model_fall(A, r[b], T[b], x, phi[b], lam, prob.lo)
            # prefer the step that adds no co-tension (the QP again on each pair's branch,
            # until no pair's grows: at most one pass per pair) unless only co-tension makes
            # progress
            x2, ub2 = x, ub
            for _ in range(len(prob.pairs)):
                ub2 = cotension_bounds(x2, T[b], prob.pairs, prob.lo, lb, ub2)
                if ub2 is None:
                    break
                x2 = solve_box_qp(H, g, lb, ub2)
            if x2 is not x:
                fall2 = _model_fall(A, r[b], T[b], x2, phi[b], lam, prob.lo)
                if fall2 > 1e-3 * fall:
                    x, fall = x2, fall2
            dT[i] = x - T[b]
            pred[i] = fall
        stationary = (np.abs(dT).max(axis=1) < MIN_STEP) | (pred <= 1e-12 * (1.0 + phi[act]))
        for b in act[stationary]:
            if fresh[b]:
                status[b] = STRAIN_LIMIT if strain_hit[b] else UNREACHABLE
            else:
                have[b] = False  # stationary on a Broyden Jacobian: refresh it first
        act, dT, pred = act[~stationary], dT[~stationary], pred[~stationary]
        if act.size == 0:
            continue
        Tn = T[act] + dT
        rt, tip_n, state_n, conv_n, peak_n = prob.solve(act, Tn, states[act])
        solves[act] += 1
        rn = prob.residual(tip_n, act)
        phin = 0.5 * (np.einsum("ki,ki->k", rn, rn) + lam * np.sum((Tn - prob.lo) ** 2, axis=1))
        over = peak_n > prob.strain_limit
        ok = conv_n & ~over & (phin < phi[act])
        for i, b in enumerate(act):
            step = np.abs(dT[i]).max()
            strain_hit[b] = over[i]
            strain_recent[s_slot, b] |= over[i]
            if ok[i]:
                rho = (phi[b] - phin[i]) / max(pred[i], 1e-300)
                dy = r[b] - rn[i]  # pose change, tolerance units
                Jac[b] += np.outer(dy - Jac[b] @ dT[i], dT[i]) / (dT[i] @ dT[i])
                fresh[b] = False
                T[b], r[b], phi[b] = Tn[i], rn[i], phin[i]
                states[b], tip[b] = state_n[i], tip_n[i]
                if B == 1:
                    res = rt
                if rho > 0.75:
                    radius[b] = max(radius[b], 2.0 * step)
                    mu[b] = max(mu[b] / 3.0, 1e-9)
                elif rho < 0.25:
                    radius[b] = 0.5 * step
            else:
                radius[b] = 0.5 * step
                mu[b] = min(mu[b] * 4.0, 1e6)
                if not fresh[b]:
                    have[b] = False  # a rejected Broyden step: refresh the Jacobian
            if radius[b] < MIN_STEP:
                status[b] = STRAIN_LIMIT if strain_hit[b] else UNREACHABLE
    met = prob.met(r)
    open_ = status < 0
    status[open_ & met] = OK
    status[open_ & ~met] = NOT_CONVERGED
    status[met & (status != SOLVE_FAILED)] = OK
    return T, states, status, iters, solves, res if B == 1 else None, Jac
