"""Loads of a static solve: cable tensions, point contacts and the tip load.

All SI, in the robot base frame. A :class:`Contact`'s force, arc length and angle may each be
an array that broadcasts against the tensions' batch shape, so a batch of candidate contact
locations is one solve.
"""

from __future__ import annotations

import bisect
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ccrobot.robot.description import CABLE_NAMES, N_CABLES, Robot
from ccrobot.statics._layout import MAX_CONTACTS, N_EXTERNAL
from ccrobot.statics.model import B_ALPHA, ModelArrays

#: How far a contact's ``radius`` may lie from the tube surface (outer_diameter / 2) or the
#: backbone (0) [m]: 1 micrometre.
RADIUS_TOL = 1e-6


def is_number(v: Any) -> bool:
    """True for a real number (Python or numpy scalar), False for a bool or anything else."""
    if type(v) is float or type(v) is int:  # the common case, without the ABC check
        return True
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


def check_flag(name: str, value: Any) -> bool:
    """``value`` as a Python bool: a bool or numpy bool, anything else a ValueError (a string
    such as "False" would otherwise read as True)."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise ValueError(f"{name} = {_short(value)}: must be True or False (a bool)")


def _short(value: Any, limit: int = 60) -> str:
    """repr of ``value`` cut to ``limit`` characters (no whole arrays in messages)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "...(cut)"


def first_bad(name: str, bad: np.ndarray, values: np.ndarray) -> str:
    """'name at [i, j] = v (n of m values)' of the first True entry of ``bad``."""
    where = tuple(int(i) for i in np.argwhere(bad)[0])
    return (f"{name} at {list(where)} = {float(values[where])} ({int(np.count_nonzero(bad))} of "
            f"{bad.size} values)")


@dataclass(frozen=True)
class Contact:
    """An external point force on the robot (a contact, or a weight).

    Parameters
    ----------
    force : array_like, shape (..., 3)
        Force applied *to* the robot, in the base frame [N] (a dead load: its direction does
        not follow the robot). Broadcasts against the tensions' batch shape. Stored as a
        float array (as are array-valued ``s`` and ``theta``).
    s : float or array_like, shape (...)
        Arc length of the contact point along the undeformed backbone from the base plane [m],
        in [0, robot length]. A point on a flexible beam sits on the beam's deformed
        centreline at its fraction of the beam (docs/model.md section 3), so every output is
        continuous in ``s``. An array gives every load case its own point (broadcast against
        the batch shape).
    theta : float or array_like, shape (...)
        Material angle of the contact point about the backbone from the C1 side [rad];
        broadcasts like ``s``.
    radius : float or None
        Distance of the point from the backbone [m]; None puts it on the tube surface
        (outer_diameter / 2); 0 puts it on the backbone (a tip weight). Any other value is
        a ValueError when the robot is known (the solve): within ``RADIUS_TOL`` (1 um) of
        the surface or of 0 only.

    Examples
    --------
    >>> import numpy as np
    >>> c = Contact(force=[0.0, 0.1, 0.0], s=np.linspace(0.01, 0.02, 5))  # 5 candidate points
    >>> np.shape(c.s)
    (5,)
    """

    force: Any
    s: Any
    theta: Any = 0.0
    radius: float | None = None

    def __post_init__(self) -> None:
        f = np.asarray(self.force, dtype=float)
        if f.ndim == 0 or f.shape[-1] != 3:
            raise ValueError(f"contact.force has shape {f.shape}: must be (..., 3) newtons")
        if not np.all(np.isfinite(f)):
            raise ValueError(f"{first_bad('contact.force', ~np.isfinite(f), f)}: must be "
                             "finite (newtons)")
        object.__setattr__(self, "force", f)  # kept as the validated float array
        for name in ("s", "theta"):
            v = getattr(self, name)
            if np.ndim(v) == 0:
                if not is_number(v) or not math.isfinite(v):
                    raise ValueError(f"contact.{name} = {_short(v)}: must be a finite number")
                if not isinstance(v, float):
                    object.__setattr__(self, name, float(v))  # a numpy or integer scalar
            else:
                a = np.asarray(v)
                if a.dtype.kind not in "iuf":
                    raise ValueError(f"contact.{name} has dtype {a.dtype}: must be numbers")
                if not np.all(np.isfinite(a)):
                    raise ValueError(f"{first_bad('contact.' + name, ~np.isfinite(a), a)}: "
                                     "must be finite numbers")
                object.__setattr__(self, name, a.astype(float))
        r = self.radius
        if r is not None and not (is_number(r) and math.isfinite(r) and r >= 0):
            raise ValueError(f"contact.radius = {_short(r)}: must be None or a number >= 0")
        if r is not None and not isinstance(r, float):
            object.__setattr__(self, "radius", float(r))


def tensions_from_mapping(tensions: dict[str, float]) -> np.ndarray:
    """(8,) tensions from a mapping like ``{"C1": 5.0, "C3": 2.0}`` (missing cables: 0 N)."""
    out = np.zeros(N_CABLES)
    seen: dict[str, Any] = {}
    for key, value in tensions.items():
        name = str(key).upper()
        if name not in CABLE_NAMES:
            raise ValueError(f"unknown cable name {_short(key)}: cables are "
                             f"{', '.join(CABLE_NAMES)}")
        if name in seen:
            raise ValueError(f"tensions: cable keys {seen[name]!r} and {key!r} both name "
                             f"cable {name} (keys are case-insensitive)")
        seen[name] = key
        if not is_number(value):
            raise ValueError(f"tensions[{key!r}] = {_short(value)}: must be a number (newtons)")
        out[CABLE_NAMES.index(name)] = value
    return out


_FLOAT64 = np.dtype(np.float64)


def validate_tensions(tensions: Any) -> np.ndarray:
    """Tensions as a float array of shape (..., 8), checked finite and >= 0 [N]."""
    if isinstance(tensions, dict):
        tensions = tensions_from_mapping(tensions)
    t = np.asarray(tensions)
    if t.dtype is _FLOAT64:
        pass
    elif t.dtype.kind not in "iuf":
        if t.dtype.kind in "bUS":
            raise ValueError(f"tensions have dtype {t.dtype}: must be numbers (newtons)")
        try:
            t = t.astype(float)
        except (TypeError, ValueError):
            raise ValueError(f"tensions = {_short(tensions)}: must be numbers (newtons)") from None
    elif t.dtype != np.float64:
        t = t.astype(float)
    if t.ndim == 0 or t.shape[-1] != N_CABLES:
        raise ValueError(
            f"tensions have shape {t.shape}: the last axis must hold the {N_CABLES} cables C1..C8"
        )
    if t.ndim == 1:  # one case: Python floats beat two numpy reductions on 8 values
        v = t.tolist()
        if min(v) >= 0.0 and math.isfinite(sum(v)):  # a NaN or inf makes the sum non-finite
            return t
    elif t.size == 0 or (t.min() >= 0.0 and math.isfinite(t.max())):  # NaN fails the first
        return t
    if not np.all(np.isfinite(t)):
        bad = ~np.isfinite(t)
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"tensions{list(where)} = {t[where]} (cable {CABLE_NAMES[where[-1]]}; "
                         f"{int(np.count_nonzero(bad))} of {t.size} values): "
                         "must be finite (newtons)")
    if np.any(t < 0):
        bad = t < 0
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"tensions{list(where)} = {t[where]} N: cable tension must be >= 0 "
            f"(cable {CABLE_NAMES[where[-1]]} cannot push; {int(np.count_nonzero(bad))} of "
            f"{t.size} values)"
        )
    return t


def contact_ring_and_point(model: ModelArrays, robot: Robot, s: Any, theta: Any,
                           radius: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Ring index (...,) and position in that ring's frame (..., 3) [m] of points at arc
    length ``s`` [m] and material angle ``theta`` [rad] (broadcast together; model.md
    section 2: a point on a beam goes to the nearer ring)."""
    if np.ndim(s) == 0 and np.ndim(theta) == 0:
        return _ring_and_point_of_one(model, robot, float(s), float(theta), radius)
    s, theta = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(theta, dtype=float))
    length = model.length
    outside = ~((s >= 0.0) & (s <= length * (1 + 1e-12)))
    if np.any(outside):
        bad = float(s[outside].flat[0])
        raise ValueError(f"contact.s = {bad * 1e3:.6g} mm: outside the robot, must lie in "
                         f"[0, {length * 1e3:.6g}] mm")
    r = contact_radius(robot, radius)
    n = model.n_beams
    start = model.ring_start
    end = model.ring_start + model.ring_length
    sv = s.reshape(-1, 1)
    # the regions in arc-length order: ring 0, beam 0, ring 1, ..., beam n - 1, ring n
    in_ring = (start <= sv) & (sv <= end)                     # (M, n + 1)
    on_beam = (end[:-1] < sv) & (sv < start[1:])              # (M, n)
    region = np.zeros((sv.shape[0], 2 * n + 1), dtype=bool)
    region[:, 0::2] = in_ring
    region[:, 1::2] = on_beam
    found = region.any(axis=1)
    first = np.argmax(region, axis=1)
    k = first // 2
    s1 = sv[:, 0]
    offset = s1 - start[k]
    beam = (first % 2 == 1) & found
    kb = np.minimum(k, n - 1) if n > 0 else k
    nearer_proximal = s1 - end[kb] <= start[np.minimum(kb + 1, n)] - s1
    offset = np.where(beam & nearer_proximal, model.ring_length[kb], offset)
    offset = np.where(beam & ~nearer_proximal, 0.0, offset)
    k = np.where(beam & ~nearer_proximal, k + 1, k)
    # past every region (s at the far end within the 1e-12 tolerance): the last ring
    offset = np.where(found, offset, np.minimum(s1 - start[n], model.ring_length[n]))
    k = np.where(found, k, n)
    local_angle = theta.reshape(-1) - model.ring_frame_twist[k]
    point = np.stack([r * np.cos(local_angle), r * np.sin(local_angle), offset], axis=-1)
    return k.reshape(s.shape).astype(np.int64), point.reshape(*s.shape, 3)


def contact_radius(robot: Robot, radius: float | None) -> float:
    """The contact point's distance from the backbone [m]: the tube surface (None, or
    outer_diameter / 2 within ``RADIUS_TOL``) or the backbone (0 within ``RADIUS_TOL``); any
    other radius is a ValueError (a point off the tube has no contact)."""
    surface = robot.outer_diameter / 2
    if radius is None:
        return surface
    if abs(radius - surface) <= RADIUS_TOL:
        return radius
    if radius <= RADIUS_TOL:
        return radius
    raise ValueError(
        f"contact.radius = {radius * 1e3:.6g} mm: must be None or "
        f"{surface * 1e3:.6g} mm (the tube surface, outer_diameter / 2) or 0 (the backbone), "
        f"within {RADIUS_TOL * 1e3:g} mm"
    )


def _ring_before(model: ModelArrays, s: float) -> tuple[int, float]:
    """(k, end) of a point at arc length ``s`` [m]: the last ring starting at or before
    ``s`` and that ring's distal end [m]; ValueError for an ``s`` off the robot."""
    length = model.length
    if not (0.0 <= s <= length * (1 + 1e-12)):
        raise ValueError(
            f"contact.s = {s * 1e3:.6g} mm: outside the robot, must lie in [0, {length * 1e3:.6g}] mm"
        )
    start = model.ring_start_list
    k = bisect.bisect_right(start, s) - 1  # the last ring starting at or before s
    return k, start[k] + model.ring_length_list[k]


def _locate(model: ModelArrays, robot: Robot, s: float,
            radius: float | None) -> tuple[int, float, float]:
    """(k, end, r) of a point at arc length ``s`` [m]: :func:`_ring_before` and the point's
    distance from the backbone [m]."""
    k, end = _ring_before(model, s)
    return k, end, contact_radius(robot, radius)


def _ring_and_point_of_one(model: ModelArrays, robot: Robot, s: float, theta: float,
                           radius: float | None) -> tuple[int, np.ndarray]:
    """:func:`contact_ring_and_point` of one point, in plain Python (a single solve's
    contact costs a few microseconds here, against ~40 us through the array version)."""
    k, end, r = _locate(model, robot, s, radius)
    n = model.n_beams
    start, ring_length = model.ring_start_list, model.ring_length_list
    if s <= end:  # inside ring k
        k_found, offset = k, s - start[k]
    elif k < n:  # on beam k (0-based), between ring k and ring k + 1: the nearer ring
        if s - end <= start[k + 1] - s:
            k_found, offset = k, ring_length[k]
        else:
            k_found, offset = k + 1, 0.0
    else:  # past the tip frame within the rounding tolerance of the length check
        k_found, offset = n, min(s - start[n], ring_length[n])
    local_angle = theta - model.ring_frame_twist[k_found]
    return k_found, np.array([r * math.cos(local_angle), r * math.sin(local_angle), offset])


def contact_site(model: ModelArrays, robot: Robot, s: Any, theta: Any,
                 radius: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where points at arc length ``s`` [m] and material angle ``theta`` [rad] (broadcast
    together) sit on the robot: (k (...,) int, local (..., 3) [m], xi (...,)).

    ``xi == 0``: the point is fixed in ring k, at ``local`` in that ring's frame. ``xi`` in
    (0, 1): the point lies on beam k (0-based, between rings k and k + 1) at fraction xi of
    its length, ``local`` its offset from the beam's centreline in the beam's bending frame
    (radius at the material angle, z = 0); the kernel places it on the deformed centreline
    (docs/model.md section 3).
    """
    if np.ndim(s) == 0 and np.ndim(theta) == 0:
        return _site_of_one(model, robot, float(s), float(theta), radius)
    s, theta = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(theta, dtype=float))
    flat = [_site_of_one(model, robot, float(a), float(b), radius)
            for a, b in zip(s.reshape(-1).tolist(), theta.reshape(-1).tolist(), strict=True)]
    k = np.array([f[0] for f in flat], dtype=np.int64).reshape(s.shape)
    local = np.array([f[1] for f in flat]).reshape(*s.shape, 3)
    xi = np.array([f[2] for f in flat]).reshape(s.shape)
    return k, local, xi


def _site_of_one(model: ModelArrays, robot: Robot, s: float, theta: float,
                 radius: float | None) -> tuple[int, np.ndarray, float]:
    """:func:`contact_site` of one point, in plain Python."""
    k, x, y, z, xi = site_parts(model, s, theta, contact_radius(robot, radius))
    return k, np.array([x, y, z]), xi


def site_parts(model: ModelArrays, s: float, theta: float,
               r: float) -> tuple[int, float, float, float, float]:
    """:func:`contact_site` of one point at distance ``r`` [m] from the backbone (a
    :func:`contact_radius`) as plain numbers (k, local x, y, z [m], xi): what a batch of
    candidates packs one by one without an array per point. ValueError for an ``s`` off
    the robot."""
    k, end = _ring_before(model, s)
    start, ring_length = model.ring_start_list, model.ring_length_list
    n = model.n_beams
    if s <= end or k >= n:  # inside ring k (or past the tip within the rounding tolerance)
        offset = min(s - start[k], ring_length[k])
        phi = theta - model.ring_frame_twist[k]
        return k, r * math.cos(phi), r * math.sin(phi), offset, 0.0
    # on beam k: fraction of the beam, offset in the beam's bending frame (twisted like ring
    # k + 1, turned by the beam's alpha)
    xi = (s - end) / (start[k + 1] - end)
    if xi >= 1.0:
        phi = theta - model.ring_frame_twist[k + 1]
        return k + 1, r * math.cos(phi), r * math.sin(phi), 0.0, 0.0
    phi = theta - model.ring_frame_twist[k + 1] - model.beam[k, B_ALPHA]
    return k, r * math.cos(phi), r * math.sin(phi), 0.0, xi


NO_EXTERNAL = (-np.ones((1, N_EXTERNAL)), np.zeros((1, N_EXTERNAL, 3)),
               np.zeros((1, N_EXTERNAL, 3)))
NO_EXTERNAL_SLOTS = (*NO_EXTERNAL, np.zeros((1, N_EXTERNAL)))


def external_load_slots(robot: Robot, model: ModelArrays, batch_shape: tuple,
                        contact: Contact | Sequence[Contact] | None, tip_force: Any):
    """(ext_ring, ext_local, ext_force, ext_xi) of the load slots of the core solver
    (``MAX_CONTACTS`` contacts, then the tip load), B rows, or ``NO_EXTERNAL_SLOTS``: a
    contact on a beam keeps its fraction xi of the beam (:func:`contact_site`)."""
    if contact is None and tip_force is None:
        return NO_EXTERNAL_SLOTS
    ext_ring, ext_local, ext_force = external_loads(robot, model, batch_shape, contact,
                                                    tip_force, _site=True)
    B = math.prod(batch_shape)
    ext_xi = np.zeros((B, N_EXTERNAL))
    contacts = () if contact is None else (
        (contact,) if isinstance(contact, Contact) else tuple(contact))
    for slot, c in enumerate(contacts):
        k, p, xi = contact_site(model, robot, c.s, c.theta, c.radius)
        ext_ring[:, slot] = _broadcast(k, batch_shape, (), "contact.s / contact.theta")
        ext_local[:, slot] = _broadcast(p, batch_shape, (3,), "contact.s / contact.theta")
        ext_xi[:, slot] = _broadcast(xi, batch_shape, (), "contact.s / contact.theta")
    return ext_ring, ext_local, ext_force, ext_xi


def external_loads(robot: Robot, model: ModelArrays, batch_shape: tuple,
                   contact: Contact | Sequence[Contact] | None, tip_force: Any,
                   _site: bool = False):
    """(ext_ring, ext_local, ext_force) of the load slots (``MAX_CONTACTS`` contacts, then
    the tip load), with B rows, or the one-row ``NO_EXTERNAL`` when there is no external
    load. A contact on a flexible beam goes to the nearer ring (the ring-fixed loads of the
    Cosserat rod baseline); the core solver uses :func:`external_load_slots`."""
    if contact is None and tip_force is None:
        return NO_EXTERNAL
    contacts = () if contact is None else (
        (contact,) if isinstance(contact, Contact) else tuple(contact))
    if len(contacts) > MAX_CONTACTS:
        raise ValueError(f"{len(contacts)} contacts given: at most {MAX_CONTACTS} per solve")
    B = math.prod(batch_shape)
    ext_ring = -np.ones((B, N_EXTERNAL), dtype=np.int64)
    ext_local = np.zeros((B, N_EXTERNAL, 3))
    ext_force = np.zeros((B, N_EXTERNAL, 3))
    for slot, c in enumerate(contacts):
        if not isinstance(c, Contact):
            raise ValueError(f"contact = {_short(c)}: must be a ccrobot.Contact")
        if not _site:  # (the caller fills ring and point itself)
            k, p = contact_ring_and_point(model, robot, c.s, c.theta, c.radius)
            ext_ring[:, slot] = _broadcast(k, batch_shape, (), "contact.s / contact.theta")
            ext_local[:, slot] = _broadcast(p, batch_shape, (3,), "contact.s / contact.theta")
        ext_force[:, slot] = _broadcast(c.force, batch_shape, (3,), "contact.force")
    if tip_force is not None:
        f = check_tip_force(tip_force)
        ext_ring[:, MAX_CONTACTS] = model.n_beams
        ext_local[:, MAX_CONTACTS] = (0.0, 0.0, model.ring_length[model.n_beams])
        ext_force[:, MAX_CONTACTS] = _broadcast(f, batch_shape, (3,), "tip_force")
    return ext_ring, ext_local, ext_force


def check_tip_force(tip_force: Any) -> np.ndarray:
    """``tip_force`` as a float array of shape (..., 3), checked finite [N]."""
    try:
        f = np.asarray(tip_force, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"tip_force = {_short(tip_force)}: must be numbers (newtons)") from None
    if f.ndim == 0 or f.shape[-1] != 3:
        raise ValueError(f"tip_force has shape {f.shape}: must be (..., 3) newtons "
                         "(fx, fy, fz in the base frame)")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{first_bad('tip_force', ~np.isfinite(f), f)}: must be finite "
                         "(newtons)")
    return f


def _broadcast(value: Any, batch_shape: tuple, tail: tuple, name: str) -> np.ndarray:
    v = np.asarray(value)
    if v.shape == tail and not batch_shape:  # one case: no broadcasting to do
        return v
    try:
        return np.broadcast_to(v, (*batch_shape, *tail)).reshape(-1, *tail)
    except ValueError:
        want = "(*batch, 3)" if tail else "the batch shape"
        raise ValueError(
            f"{name} has shape {v.shape}: must broadcast to {want} = {(*batch_shape, *tail)}"
        ) from None
