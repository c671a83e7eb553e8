"""Jacobians of the static model: how the tip pose (and the backbone) moves per newton of cable
tension, and per newton of a contact force, at a solved state with its friction memory.

Method: batched central differences through the compiled batch kernel. All perturbed load
cases of one call (two per tension, two per contact force component, and the centre) are ONE
batch solve, warm-started at the solved state and solved to ``JACOBIAN_TOL`` (1e-12), so the
finite-difference noise stays far below the truncation error (docs/control.md, "Jacobian").
Every perturbed case keeps the friction memory of the solved state's ``previous`` (the span
tensions it was solved from): a span that sticks there sticks under the perturbation and one
that slips keeps slipping, which is the regime a small command step from that state meets on
the hardware.

Conventions (docs/control.md): ``tip_position`` is d p_tip / d T_a [m/N], base frame;
``tip_rotation`` is the *spatial* angular velocity per newton, omega with
[omega]_x = (dR/dT_a) R^T, base frame [rad/N]; ``backbone`` the same as ``tip_position`` for
the origin of every beam's tip face (the ring distal of each beam); ``contact`` is
d p_tip / d F [m/N] for a force F (base frame) at arc length ``contact_s``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from ccrobot.robot.description import N_CABLES
from ccrobot.statics.loads import Contact, is_number, validate_tensions
from ccrobot.statics.result import StaticsResult

#: Stopping tolerance of the solves behind a Jacobian (the solver's own ``tol`` is 1e-8 by
#: default): 1e-12 keeps the solver's error in a difference quotient <= 1e-8 of the entry.
JACOBIAN_TOL = 1e-12

#: Default tension step of the central differences [N].
TENSION_STEP = 1e-3

#: Default contact-force step of the central differences [N].
FORCE_STEP = 1e-3

_tight: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class Jacobian:
    """Derivatives of the static solution at one solved state per load case.

    Attributes
    ----------
    tip_position : (..., 3, 8)
        d p_tip / d T_a, base frame [m/N]; column a is cable C(a+1).
    tip_rotation : (..., 3, 8)
        Spatial angular velocity of the tip frame per newton: omega_a with
        [omega_a]_x = (dR/dT_a) R^T, base frame [rad/N].
    backbone : (..., P, 3, 8) or None
        d p_k / d T_a for the origin p_k of each beam's tip face (P = the robot's beam
        count), base frame [m/N]; None unless asked for (``backbone=True``).
    contact : (..., 3, 3) or None
        d p_tip / d F_j for a force F (base frame) at arc length ``contact_s`` [m/N]
        (column j: force component j); None unless ``contact_s`` was given.
    tip_rotation_contact : (..., 3, 3) or None
        The spatial angular velocity of the tip per newton of that force [rad/N].
    cable_length : (..., 8, 8)
        d l_a / d T_b: change of cable a's path length (base entry to anchor) per newton of
        cable b [m/N] (what a capstan command needs besides the drive's compliance).
    result : StaticsResult
        The solved state (at ``JACOBIAN_TOL``) the derivatives belong to.
    valid : (...,) bool
        The state and every perturbed solve converged; the derivatives are NaN elsewhere.
    """

    tip_position: np.ndarray
    tip_rotation: np.ndarray
    backbone: np.ndarray | None
    contact: np.ndarray | None
    tip_rotation_contact: np.ndarray | None
    cable_length: np.ndarray
    result: StaticsResult
    valid: np.ndarray


def tight_solver(solver):
    """A Solver of the same robot and options as ``solver`` at ``JACOBIAN_TOL`` (kept per
    solver)."""
    tight = _tight.get(solver)
    if tight is None:
        opts = dict(solver.options)
        opts["tol"] = min(JACOBIAN_TOL, opts["tol"])
        opts["max_iter"] = max(opts["max_iter"], 500)
        tight = type(solver)(
            solver.robot, **opts, full_output=True, memory_budget=solver.memory_budget
        )
        _tight[solver] = tight
    return tight


def _stack(value: Any, batch: tuple, k: int, tail: tuple) -> np.ndarray:
    """``value`` broadcast to (*batch, *tail), then repeated over a new axis: (*batch, k,
    *tail)."""
    v = np.broadcast_to(np.asarray(value, dtype=float), (*batch, *tail))
    return np.broadcast_to(np.expand_dims(v, len(batch)), (*batch, k, *tail))


def _stack_contacts(contacts, batch: tuple, k: int) -> list[Contact]:
    if contacts is None:
        return []
    items = [contacts] if isinstance(contacts, Contact) else list(contacts)
    out = []
    for c in items:
        if not isinstance(c, Contact):
            raise ValueError(f"contacts = {c!r}: must be ccrobot.Contact instances")
        if np.ndim(c.s) == 0 and np.ndim(c.theta) == 0 and np.shape(c.force) == (3,):
            out.append(c)  # the same load in every case: broadcast by the solver
            continue
        out.append(
            Contact(
                force=_stack(c.force, batch, k, (3,)),
                s=_stack(c.s, batch, k, ()),
                theta=_stack(c.theta, batch, k, ()),
                radius=c.radius,
            )
        )
    return out


def _omega(R_plus: np.ndarray, R_minus: np.ndarray, R0: np.ndarray, two_h: float) -> np.ndarray:
    """Spatial angular velocity (..., 3) from rotations at +h and -h about R0: the vee of the
    skew part of (R+ - R-) R0^T / 2h."""
    W = np.einsum("...ij,...kj->...ik", R_plus - R_minus, R0) / two_h
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def jacobian(
    solver,
    tensions: Any,
    *,
    previous: Any = None,
    contacts=None,
    tip_force: Any = None,
    backbone: bool = False,
    contact_s: float | None = None,
    contact_theta: float = 0.0,
    contact_radius: float | None = None,
    unloading: Any = False,
    x0: Any = None,
    step: float = TENSION_STEP,
    force_step: float = FORCE_STEP,
    direction: str = "central",
) -> Jacobian:
    """Jacobians of the tip pose (and optionally the backbone points and the tip w.r.t. a
    contact force) w.r.t. the eight cable tensions at the solved state of ``tensions``.

    Parameters
    ----------
    solver : Solver
        The model (robot and options); the solves behind the Jacobian use its options at
        ``JACOBIAN_TOL``.
    tensions : array_like, shape (..., 8)
        Proximal tensions of C1..C8 [N], >= 0.
    previous, contacts, tip_force, unloading, x0
        As in :meth:`Solver.solve`: ``previous`` is the friction memory (the previous result
        or its span tensions) that the state and every perturbation are solved with, so the
        Jacobian is that of sticking spans where they stick and of slipping spans where they
        slip. ``contacts`` may have at most 3 entries when ``contact_s`` is given.
    backbone : bool
        Also d p_k / d T for the origin of every beam's tip face.
    contact_s : float, optional
        Arc length [m] of a (zero) contact force whose derivative d p_tip / d F is wanted;
        ``contact_theta`` [rad] and ``contact_radius`` [m] (None: the tube surface, 0: the
        backbone) place it as in :class:`~ccrobot.statics.Contact`.
    step, force_step : float
        Difference steps h [N].
    direction : {"central", "increase", "decrease"}
        The tension derivatives: "central" (f(T + h) - f(T - h)) / 2h; "increase" the
        one-sided (-3 f(T) + 4 f(T + h) - f(T + 2h)) / 2h, the response to pulling a cable
        in; "decrease" (3 f(T) - 4 f(T - h) + f(T - 2h)) / 2h, to paying it out (NaN for
        a cable below 2h). All second order. Where friction memory makes the response
        one-sided (a state whose spans sit on the edge of their friction cone, such as a
        result solved with itself as ``previous``: pulling on slips, paying out sticks),
        "increase" and "decrease" are the two responses and "central" their mean. A central
        tension below h is differenced as "increase" (no tension below 0 N).

    Returns
    -------
    Jacobian
        Leading shape ``...`` (the tensions' batch shape). Cases whose state or a perturbed
        solve did not converge are NaN with ``valid`` False (``result.status`` says why for
        the state).

    Notes
    -----
    Within one friction regime the model is smooth; at the tension where a span passes
    from sticking to slipping (or a notch closes) the derivative jumps, and the difference
    quotient there is a mix of the two one-sided derivatives.
    """
    if direction not in ("central", "increase", "decrease"):
        raise ValueError(f"direction = {direction!r}: must be 'central', 'increase' or 'decrease'")
    for name, v in (("step", step), ("force_step", force_step)):
        if not (is_number(v) and 0 < v <= 1.0):
            raise ValueError(f"{name} = {v!r}: must be a number in (0, 1] N")
    if contact_s is not None and not (is_number(contact_s) and np.isfinite(contact_s)):
        raise ValueError(f"contact_s = {contact_s!r}: must be a finite arc length [m]")
    t = validate_tensions(tensions)
    batch = t.shape[:-1]
    tight = tight_solver(solver)
    centre = tight.solve(
        t, previous=previous, contacts=contacts, tip_force=tip_force, unloading=unloading, x0=x0
    )
    n_f = 0 if contact_s is None else 6
    K = 1 + 2 * N_CABLES + n_f
    # the stencil: case 0 the centre; cases 1 + 2a and 2 + 2a those of cable a at T + o1 and
    # T + o2; the derivative (c0 f(T) + c1 f(T + o1) + c2 f(T + o2)) / 2h
    h = float(step)
    no_column = np.zeros(t.shape, dtype=bool)
    if direction == "central":
        fwd = t < h  # (..., 8): no T - h < 0
        o1, o2 = np.full(t.shape, h), np.where(fwd, 2 * h, -h)
        coef = np.where(fwd[..., None], [-3.0, 4.0, -1.0], [0.0, 1.0, -1.0])
    elif direction == "increase":
        o1, o2 = np.full(t.shape, h), np.full(t.shape, 2 * h)
        coef = np.broadcast_to(np.array([-3.0, 4.0, -1.0]), (*t.shape, 3))
    else:
        no_column = t < 2 * h  # cannot pay out below 0 N
        o1, o2 = np.where(no_column, h, -h), np.where(no_column, 2 * h, -2 * h)
        coef = np.broadcast_to(np.array([3.0, -4.0, 1.0]), (*t.shape, 3))
    tk = np.repeat(t[..., None, :], K, axis=-2).copy()  # (..., K, 8)
    a = np.arange(N_CABLES)
    tk[..., 1 + 2 * a, a] += o1
    tk[..., 2 + 2 * a, a] += o2
    items = _stack_contacts(contacts, batch, K)
    if contact_s is not None:
        if len(items) >= 4:
            raise ValueError(
                f"contacts: {len(items)} given; at most 3 with contact_s (the "
                "solver takes 4 contacts)"
            )
        F = np.zeros((*batch, K, 3))
        j = np.arange(3)
        F[..., 1 + 2 * N_CABLES + 2 * j, j] = force_step
        F[..., 2 + 2 * N_CABLES + 2 * j, j] = -force_step
        items.append(
            Contact(force=F, s=float(contact_s), theta=float(contact_theta), radius=contact_radius)
        )
    prev = previous
    if previous is not None:
        span = previous.span_tensions if isinstance(previous, StaticsResult) else previous
        if span is None:
            raise ValueError(
                "previous was solved with full_output=False: it has no "
                "span_tensions, which friction with memory needs"
            )
        span = np.asarray(span, dtype=float)
        prev = _stack(span, batch, K, span.shape[-2:])
    unl = (
        unloading
        if isinstance(unloading, bool | np.bool_)
        else np.broadcast_to(np.asarray(unloading)[..., None], (*batch, K))
    )
    tf = None if tip_force is None else _stack(tip_force, batch, K, (3,))
    x = np.broadcast_to(centre.state[..., None, :, :], (*batch, K, *centre.state.shape[-2:]))
    res = tight.solve(tk, previous=prev, contacts=items or None, tip_force=tf, unloading=unl, x0=x)
    ok = np.all(res.converged, axis=-1) & centre.converged
    p = res.tip_position  # (..., K, 3)
    R = res.tip_pose[..., :3, :3]
    R0 = centre.tip_pose[..., None, :3, :3]

    def diff(f0, f):
        """(c0 f0 + c1 f1 + c2 f2) / 2h for outputs f (..., K, *tail) and f0 (..., *tail):
        shape (..., 8, *tail)."""
        ax = len(batch)
        tail = (1,) * (f.ndim - ax - 1)
        c0, c1, c2 = (coef[..., k].reshape(*coef.shape[:-1], *tail) for k in range(3))
        f1 = np.take(f, 1 + 2 * a, axis=ax)
        f2 = np.take(f, 2 + 2 * a, axis=ax)
        return (c0 * np.expand_dims(f0, ax) + c1 * f1 + c2 * f2) / (2 * h)

    J_p = np.swapaxes(diff(centre.tip_position, p), -1, -2)
    dR = diff(centre.tip_pose[..., :3, :3], R)  # (..., 8, 3, 3)
    J_r = np.swapaxes(_omega(dR, np.zeros_like(dR), R0, 1.0), -1, -2)
    J_l = np.swapaxes(diff(centre.cable_lengths, res.cable_lengths), -1, -2)
    J_b = None
    if backbone:
        dq = diff(centre.T_base_beam_tip[..., :3, 3], res.T_base_beam_tip[..., :3, 3])
        J_b = np.moveaxis(dq, -3, -1)  # (..., P, 3, 8)
    if no_column.any():
        for arr in (J_p, J_r, J_l) + (() if J_b is None else (J_b,)):
            arr[np.broadcast_to(no_column[..., None, :], arr.shape)] = np.nan
    J_c = J_rc = None
    if contact_s is not None:
        j = np.arange(3)
        i_p, i_m = 1 + 2 * N_CABLES + 2 * j, 2 + 2 * N_CABLES + 2 * j
        J_c = np.swapaxes((p[..., i_p, :] - p[..., i_m, :]) / (2 * force_step), -1, -2)
        J_rc = np.swapaxes(_omega(R[..., i_p, :, :], R[..., i_m, :, :], R0, 2 * force_step), -1, -2)
    bad = ~ok
    if np.any(bad):
        for arr in (J_p, J_r, J_l, J_b, J_c, J_rc):
            if arr is not None:
                arr[bad] = np.nan
    return Jacobian(
        tip_position=J_p,
        tip_rotation=J_r,
        backbone=J_b,
        contact=J_c,
        tip_rotation_contact=J_rc,
        cable_length=J_l,
        result=centre,
        valid=ok,
    )
