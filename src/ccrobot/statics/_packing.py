"""Input packing of :class:`ccrobot.statics.Solver`: the arguments of a solve (tensions,
contacts, tip force, friction mode, warm start, previous span tensions) checked and written
into the kernel's flat input buffer (:mod:`ccrobot.statics._layout`).

Each function takes the Solver as its first argument; the Solver binds them as its private
methods (``_inputs``, ``_single_inputs``, ``_initial_state``, ``_previous_tensions``), so a
call costs what a method call did. :func:`single_inputs` is the cheap path of one loading
case: a copy of the Solver's prepacked template with the tensions (and a warm start, contacts
or a tip force) written in.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ccrobot.robot.description import N_CABLES
from ccrobot.statics import _layout
from ccrobot.statics.loads import (
    Contact,
    _short,
    contact_site,
    external_load_slots,
    validate_tensions,
)
from ccrobot.statics.result import StaticsResult


def solve_inputs(solver, tensions, contacts, tip_force, unloading, x0, previous=None):
    """(tensions (B, 8), batch shape, packed input buffer)."""
    t = validate_tensions(tensions)
    if t.ndim == 1 and contacts is None and unloading is False and previous is None:
        fin = single_inputs(solver, t, None, tip_force, x0)  # the cheap path of one case
        if fin is not None:
            return t[None], (), fin
    if contacts is not None and not isinstance(contacts, Contact | list | tuple):
        raise ValueError(
            f"contact = {contacts!r}: must be a ccrobot.Contact, a sequence of them, or None"
        )
    batch_shape = t.shape[:-1]
    if contacts is not None:
        batch_shape = contact_batch_shape(batch_shape, contacts)
        if batch_shape != t.shape[:-1]:
            t = np.broadcast_to(t, (*batch_shape, N_CABLES))
    B = math.prod(batch_shape)
    if B > 1:
        _layout.check_batch_memory(
            B, solver.n_beams, solver._J, solver._nc, solver.full_output, solver.memory_budget
        )
    tb = t.reshape(B, N_CABLES)
    if B == 1 and unloading is False and previous is None:
        fin = single_inputs(solver, tb[0], contacts, tip_force, x0)
        if fin is not None:
            return tb, batch_shape, fin
    if isinstance(unloading, bool | np.bool_):
        unl = bool(unloading)
    else:
        u = np.asarray(unloading)
        if u.dtype.kind != "b":
            raise ValueError(
                f"unloading = {_short(unloading)} (dtype {u.dtype}): must be "
                "True, False or an array of bools"
            )
        try:
            unl = np.broadcast_to(u, batch_shape).reshape(B)
        except ValueError:
            raise ValueError(
                f"unloading has shape {np.shape(unloading)}: must broadcast to {batch_shape}"
            ) from None
    ext = external_load_slots(solver.robot, solver.model, batch_shape, contacts, tip_force)
    if previous is None:
        friction = np.where(unl, _layout.FRICTION_UNLOADING, _layout.FRICTION_LOADING)
        T_prev = solver._no_memory
    else:
        friction = _layout.FRICTION_MEMORY
        T_prev = previous_tensions(solver, previous, batch_shape)
        if x0 is None and isinstance(previous, StaticsResult):
            x0 = previous.state
    x = initial_state(solver, x0, batch_shape)
    return (
        tb,
        batch_shape,
        _layout.pack_inputs(B, solver.n_beams, solver._J, tb, friction, ext, T_prev, x),
    )


def previous_tensions(solver, previous: Any, batch_shape: tuple) -> np.ndarray:
    """Span tensions of ``previous`` (a result or an array), shape (B, 8, J - 1) or
    (8, J - 1); NaN (no memory) where a span does not exist."""
    if isinstance(previous, StaticsResult):
        if previous.span_tensions is None:
            raise ValueError(
                "previous was solved with full_output=False: it has no "
                "span_tensions, which friction with memory needs"
            )
        previous = previous.span_tensions
    shape = (solver._nc, solver._J - 1)
    T = np.asarray(previous, dtype=float)
    try:
        T = np.broadcast_to(T, (*batch_shape, *shape)).reshape(-1, *shape)
    except ValueError:
        raise ValueError(
            f"previous span tensions have shape {T.shape}: must broadcast to "
            f"(*batch, 8, J - 1) = {(*batch_shape, *shape)}"
        ) from None
    if np.any(T < 0) or np.any(np.isinf(T)):
        raise ValueError("previous span tensions must be >= 0 and finite (NaN: no memory)")
    return T[0] if T.shape[0] == 1 else T


def single_inputs(solver, t: np.ndarray, contacts, tip_force, x0=None) -> np.ndarray | None:
    """Input buffer of one loading case (from straight, or from a finite (N, 3) ``x0`` /
    result), written straight into a copy of the template (the cheap path of a single
    solve); None where the general path must handle (or reject) the inputs."""
    fin = solver._template.copy()
    fin[:N_CABLES] = t
    if x0 is not None:
        x = x0.state if isinstance(x0, StaticsResult) else x0
        if (
            not isinstance(x, np.ndarray)
            or x.shape != (solver.n_beams, 3)
            or not (np.isfinite(x).all())
        ):
            return None
        fin[solver._x0_offset : solver._x0_offset + 3 * solver.n_beams] = x.ravel()
    if contacts is None and tip_force is None:
        return fin
    o_ring, o_local, o_force, o_xi = solver._ext_offsets
    if contacts is not None:
        items = (contacts,) if isinstance(contacts, Contact) else contacts
        if len(items) > _layout.MAX_CONTACTS:
            return None
        for slot, c in enumerate(items):
            if (
                not isinstance(c, Contact)
                or c.force.shape != (3,)
                or np.ndim(c.s)
                or (np.ndim(c.theta))
            ):
                return None
            k, p, xi = contact_site(solver.model, solver.robot, c.s, c.theta, c.radius)
            fin[o_ring + slot] = k
            fin[o_xi + slot] = xi
            fin[o_local + 3 * slot : o_local + 3 * slot + 3] = p
            fin[o_force + 3 * slot : o_force + 3 * slot + 3] = c.force
    if tip_force is not None:
        try:
            f = np.asarray(tip_force, dtype=float)
        except (TypeError, ValueError):
            return None  # the general path names the field
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            return None
        n, slot = solver.n_beams, _layout.MAX_CONTACTS
        fin[o_ring + slot] = n
        fin[o_local + 3 * slot : o_local + 3 * slot + 3] = (0.0, 0.0, solver.model.ring_length[n])
        fin[o_force + 3 * slot : o_force + 3 * slot + 3] = f
    return fin


def initial_state(solver, x0: Any, batch_shape: tuple) -> np.ndarray:
    """Initial states, shape (B, N, 3) or (N, 3) for all (straight by default)."""
    n = solver.n_beams
    if x0 is None:
        return solver.model.straight_state
    if isinstance(x0, StaticsResult):
        x0 = x0.state
    x = np.asarray(x0, dtype=float)
    try:
        x = np.broadcast_to(x, (*batch_shape, n, 3)).reshape(-1, n, 3)
        if x.shape[0] == 1:
            x = x[0]
    except ValueError:
        raise ValueError(
            f"x0 has shape {x.shape}: must broadcast to (*batch, N, 3) = {(*batch_shape, n, 3)}"
        ) from None
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 contains non-finite values")
    return x


def contact_batch_shape(batch_shape: tuple, contacts) -> tuple:
    """The batch shape of tensions and contacts together: a contact's ``s``, ``theta`` and
    force (less its last axis) broadcast against the tensions' batch shape."""
    shapes = [batch_shape]
    for c in (contacts,) if isinstance(contacts, Contact) else contacts:
        if isinstance(c, Contact):
            shapes += [np.shape(c.s), np.shape(c.theta), np.shape(c.force)[:-1]]
    if all(shape == () for shape in shapes[1:]):  # scalar contacts: the tensions' batch
        return batch_shape
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError(
            f"contact s, theta and force batch shapes {shapes[1:]} do not broadcast against "
            f"the tensions' batch shape {batch_shape}"
        ) from None
