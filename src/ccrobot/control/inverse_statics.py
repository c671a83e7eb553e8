"""Inverse statics: cable tensions that put the tip at a target position (and orientation),
within the pretension floor, the cable limits and the strain limit, with the friction memory
of the current state (docs/control.md).

Method: a damped Gauss-Newton (Levenberg-Marquardt) iteration on the forward model, each step a
small box-constrained QP (:func:`~ccrobot.control.boxqp.solve_box_qp`) over the eight tensions:

    minimize  |W (J dT - r)|^2 + lam |T + dT - T_floor|^2 + mu |dT|^2
    subject to  max(T_floor, T - Delta) <= T + dT <= min(T_limit, T + Delta)

with r the pose error in tolerance units (W: 1 / tol_mm per mm, 1 / tol_deg per degree), J
the forward-difference Jacobian of the tip pose w.r.t. the tensions (one batch solve of 8
cases per target, warm-started, with the friction memory) refreshed by Broyden updates after
good steps, lam = ``effort_weight`` the least-effort regulariser (among the tensions that meet
the target it picks the least |T - T_floor|, so the antagonist of each pulled cable stays at the
floor: least pair co-tension) and Delta a trust radius [N]. A step whose solve fails or that
strains a beam past the limit is rejected and the radius halved.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from ccrobot.control.gauss_newton import Problem, iterate, vee_log
from ccrobot.control.result import INVERSE_REASONS, InverseResult, InverseStatus
from ccrobot.robot.description import N_CABLES
from ccrobot.statics import Jacobian, Solver, StaticsResult

#: Default pretension floor of every cable [N] (keeps the cables taut on their capstans).
DEFAULT_PRETENSION = 0.3
#: Default upper limit of every cable [N] (the presets' one-cable range is 9.5 N).
DEFAULT_LIMIT = 10.0


def _per_cable(name: str, value: Any) -> np.ndarray:
    if type(value) is float or type(value) is int:  # the common case, without numpy
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} = {value!r}: must be finite and >= 0 N")
        return np.full(N_CABLES, float(value))
    try:
        a = None if isinstance(value, str | bool) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape not in ((), (N_CABLES,)):
        raise ValueError(f"{name} = {value!r}: must be a number or 8 numbers (C1..C8) [N]")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} = {value!r}: must be finite and >= 0 N")
    return np.broadcast_to(a, (N_CABLES,)).astype(float)


def _check(
    solver,
    target_position,
    target_rotation,
    pretension,
    limits,
    strain_limit,
    tol_mm,
    tol_deg,
    max_iter,
):
    if not isinstance(solver, Solver):
        raise ValueError(f"solver = {solver!r}: must be a ccrobot.Solver")
    try:
        p = np.asarray(target_position, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"target_position = {target_position!r}: must be numbers (..., 3) [m]"
        ) from None
    if p.ndim < 1 or p.shape[-1] != 3:
        raise ValueError(f"target_position has shape {p.shape}: must be (..., 3) [m]")
    if not np.all(np.isfinite(p)):
        raise ValueError("target_position contains NaN or inf: must be finite [m]")
    R = None
    if target_rotation is not None:
        R = np.asarray(target_rotation, dtype=float)
        if R.shape[-2:] != (3, 3) or R.shape[:-2] not in ((), p.shape[:-1]):
            raise ValueError(
                f"target_rotation has shape {R.shape}: must be (3, 3) or {(*p.shape[:-1], 3, 3)}"
            )
        if not np.all(np.isfinite(R)):
            raise ValueError("target_rotation contains NaN or inf")
        orth = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max()
        if orth > 1e-6 or np.any(np.linalg.det(R) < 0):
            raise ValueError(
                f"target_rotation is not a rotation matrix (|R R^T - I| = "
                f"{orth:.2g}, allowed 1e-6; det must be +1)"
            )
        R = np.broadcast_to(R, (*p.shape[:-1], 3, 3))
    lo = _per_cable("pretension", pretension)
    hi = _per_cable("limits", limits)
    if np.any(hi <= lo):
        a = int(np.argmax(hi <= lo))
        raise ValueError(f"limits[C{a + 1}] = {hi[a]:g} N: must exceed the pretension {lo[a]:g} N")
    if strain_limit is None:
        strain_limit = solver.robot.material.strain_limit
    if isinstance(strain_limit, bool) or not (
        isinstance(strain_limit, numbers.Real) and 0 < strain_limit <= 1
    ):
        raise ValueError(f"strain_limit = {strain_limit!r}: must be None or in (0, 1]")
    for name, v, top in (("tol_mm", tol_mm, 100.0), ("tol_deg", tol_deg, 90.0)):
        if isinstance(v, bool) or not (isinstance(v, numbers.Real) and 0 < v <= top):
            raise ValueError(f"{name} = {v!r}: must be in (0, {top:g}]")
    if (
        isinstance(max_iter, bool)
        or not isinstance(max_iter, numbers.Integral)
        or not (1 <= max_iter <= 1000)
    ):
        raise ValueError(f"max_iter = {max_iter!r}: must be an integer in [1, 1000]")
    return p, R, lo, hi, float(strain_limit)


def inverse(
    solver: Solver,
    target_position: Any,
    *,
    target_rotation: Any = None,
    previous: StaticsResult | None = None,
    x0_tensions: Any = None,
    pretension: Any = DEFAULT_PRETENSION,
    limits: Any = DEFAULT_LIMIT,
    strain_limit: float | None = None,
    tol_mm: float = 0.05,
    tol_deg: float = 0.1,
    max_iter: int = 40,
    effort_weight: float = 1e-2,
    jacobian: Any = None,
    axes: str = "xyz",
) -> InverseResult:
    """Tensions that put the tip at ``target_position`` (and ``target_rotation``).

    Parameters
    ----------
    solver : Solver
        The forward model.
    target_position : array_like, shape (..., 3)
        Tip position targets in the base frame [m]; the batch shape ``...`` of the result.
    target_rotation : array_like, shape (3, 3) or (..., 3, 3), optional
        Tip orientation targets R_base_tip; the error is the angle of R_target R_tip^T.
    previous : StaticsResult, optional
        The current state (batch shape ``...`` or ``()``): its ``state`` warm-starts every
        solve and its ``span_tensions`` are the friction memory, so a small step sticks or
        slips as the hardware would. None: loading friction from straight. Given with
        ``x0_tensions``, it is taken as the forward solution at those tensions (it is not
        solved again).
    x0_tensions : array_like, shape (8,) or (..., 8), optional
        Starting tensions (the current command), clipped into [pretension, limits]; default
        the pretension floor.
    pretension, limits : float or (8,)
        Lower and upper tension bounds per cable [N]; limits must exceed the pretension.
    strain_limit : float, optional
        Largest peak beam strain allowed [-]; default the robot's ``material.strain_limit``.
    tol_mm, tol_deg : float
        The target counts as met within tol_mm [mm] (and tol_deg [deg] when a rotation target
        is given).
    max_iter : int
        Gauss-Newton iterations per target.
    effort_weight : float
        lam of the least-effort term, in squared tolerance units per N^2.
    jacobian : Jacobian or array_like (..., m, 8), optional
        A Jacobian of the tip pose at (or near) the start: a :class:`~ccrobot.statics.Jacobian`
        or the ``jacobian`` of the last :class:`InverseResult` (rows: position [m/N], then
        the spatial rotation [rad/N] when ``target_rotation`` is given). It replaces the
        first forward-difference Jacobian (8 solves) until a step fails on it: the fast path
        of a command loop.
    axes : str
        The position components targeted, a subset of "xyz" (default all three): "xy" leaves
        the tip's z free (a dual robot's z is weakly controllable: docs/control.md); the
        component not named is ignored in ``error_mm`` and the status.

    Returns
    -------
    InverseResult
        Never raises for a target that is not met: ``status`` and ``reason`` say why
        (UNREACHABLE and STRAIN_LIMIT return the nearest pose found).
    """
    p, R, lo, hi, eps = _check(
        solver,
        target_position,
        target_rotation,
        pretension,
        limits,
        strain_limit,
        tol_mm,
        tol_deg,
        max_iter,
    )
    if not (isinstance(effort_weight, numbers.Real) and 0 < effort_weight < 1):
        raise ValueError(f"effort_weight = {effort_weight!r}: must be in (0, 1)")
    batch = p.shape[:-1]
    B = math.prod(batch)
    pf = p.reshape(B, 3)
    Rf = None if R is None else R.reshape(B, 3, 3)
    if x0_tensions is None:
        T = np.repeat(lo[None], B, axis=0)
    else:
        t = np.asarray(x0_tensions, dtype=float)
        if t.shape[-1:] != (N_CABLES,) or not np.all(np.isfinite(t)):
            raise ValueError(f"x0_tensions has shape {t.shape}: must be finite (..., 8) [N]")
        try:
            T = np.broadcast_to(t, (*batch, N_CABLES)).reshape(B, N_CABLES)
        except ValueError:
            raise ValueError(
                f"x0_tensions has shape {t.shape}: must broadcast to {(*batch, N_CABLES)}"
            ) from None
        T = np.clip(T, lo, hi)
    n, J1 = solver.n_beams, solver.model.node_ring.shape[1] - 1
    memory = state = None
    if previous is not None:
        if not isinstance(previous, StaticsResult) or previous.span_tensions is None:
            raise ValueError(
                "previous must be a StaticsResult solved with full_output=True "
                "(its span_tensions are the friction memory)"
            )
        try:
            memory = (
                np.broadcast_to(previous.span_tensions, (*batch, N_CABLES, J1))
                .reshape(B, N_CABLES, J1)
                .copy()
            )
            state = np.broadcast_to(previous.state, (*batch, n, 3)).reshape(B, n, 3).copy()
        except ValueError:
            raise ValueError(
                f"previous has batch shape {previous.status.shape}: must "
                f"broadcast to the targets' {batch}"
            ) from None
    if (
        not isinstance(axes, str)
        or not axes
        or set(axes) - set("xyz")
        or len(set(axes)) != len(axes)
    ):
        raise ValueError(f"axes = {axes!r}: must name each of x, y, z at most once (e.g. 'xy')")
    mask = np.array([c in axes for c in "xyz"], dtype=float)
    prob = Problem(solver, pf, Rf, lo, hi, eps, tol_mm, tol_deg, memory, mask)
    start = None
    if (
        previous is not None
        and x0_tensions is not None
        and np.array_equal(T, np.broadcast_to(np.asarray(x0_tensions, dtype=float), T.shape))
    ):
        tip = np.broadcast_to(previous.tip_pose, (*batch, 4, 4)).reshape(B, 4, 4).copy()
        conv = np.broadcast_to(previous.converged, batch).reshape(B).copy()
        start = (previous if batch == () else None, tip, state, conv)
    jac = _scaled_jacobian(jacobian, prob, batch)
    T, states, status, iters, solves, last, Jac = iterate(
        prob, T, state, max_iter, effort_weight, start, jac
    )
    scale = np.concatenate([prob.wp, np.full(prob.m - 3, prob.wr)])[:, None]
    J_si = np.divide(Jac, scale, out=np.zeros_like(Jac), where=scale > 0)
    return _finish(prob, T, states, status, iters, solves, batch, last, J_si)


def _scaled_jacobian(jacobian, prob, batch) -> np.ndarray | None:
    """A given Jacobian (SI) as (B, m, 8) in the iteration's tolerance units per newton."""
    if jacobian is None:
        return None
    if isinstance(jacobian, Jacobian):
        rows = [jacobian.tip_position] + ([jacobian.tip_rotation] if prob.m == 6 else [])
        J = np.concatenate(rows, axis=-2)
    else:
        J = np.asarray(jacobian, dtype=float)
    try:
        J = np.broadcast_to(J, (*batch, prob.m, N_CABLES)).reshape(-1, prob.m, N_CABLES)
    except ValueError:
        raise ValueError(
            f"jacobian has shape {np.shape(J)}: must broadcast to {(*batch, prob.m, N_CABLES)}"
        ) from None
    if not np.all(np.isfinite(J)):
        raise ValueError("jacobian contains NaN or inf (an invalid Jacobian: check its valid)")
    scale = np.concatenate([prob.wp, np.full(prob.m - 3, prob.wr)])
    return J * scale[:, None]


def _finish(prob, T, states, status, iters, solves, batch, last, Jac) -> InverseResult:
    """The result: the last accepted solve of a single target, else the forward solution at
    the final tensions (warm at their states: one batch call)."""
    if batch == () and last is not None:
        final = last
    else:
        final = prob.full.solve(
            T.reshape(*batch, N_CABLES),
            previous=None
            if prob.memory is None
            else prob.memory.reshape(*batch, *prob.memory.shape[1:]),
            x0=states.reshape(*batch, *states.shape[1:]),
        )
        solves = solves + 1
    flat_tip = final.tip_pose.reshape(-1, 4, 4)
    tip = flat_tip[:, :3, 3]
    err = np.linalg.norm((prob.p - tip) * prob.mask, axis=1) * 1e3
    if prob.R is None:
        rot = np.zeros(T.shape[0])
    else:
        w = vee_log(np.einsum("kij,klj->kil", prob.R, flat_tip[:, :3, :3]))
        rot = np.degrees(np.linalg.norm(w, axis=1))
    status = status.astype(np.int64)
    reasons = np.array([INVERSE_REASONS[InverseStatus(s)] for s in status], dtype=object)

    def shape(a):
        return a.reshape((*batch, *a.shape[1:]))

    return InverseResult(
        tensions=shape(T),
        tip_position=shape(tip),
        error_mm=shape(err),
        rotation_error_deg=shape(rot),
        status=shape(status),
        reason=str(reasons[0]) if batch == () else shape(reasons),
        result=final,
        iterations=shape(iters),
        solves=shape(solves),
        jacobian=shape(Jac),
    )
