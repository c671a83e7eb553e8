"""Points and frames along the solved backbone, and the cables' wrench on the F/T sensor.

All in the robot base frame (SI). The static model's frames are those of
:class:`ccrobot.StaticsResult` (``full_output=True``): ring k's frame is the tip face of beam
k - 1 (the base ring is the base frame); a ring is rigid, so a point at arc length s inside
ring k lies at offset s - ring_start[k] along the ring's axis; a point on a notch beam is
interpolated between the beam's base face and tip face (the beam is 0.7 mm long: the
deformed centreline's deviation from the chord is a few micrometres).
"""

from __future__ import annotations

import numpy as np

from ccrobot.estimation._kernels import frames_along
from ccrobot.statics import ModelArrays, StaticsResult

__all__ = [
    "backbone_frames",
    "backbone_frames_reference",
    "cable_wrench_matrix",
    "ring_of",
    "wrench_adjoint",
    "wrench_to_base",
]


def ring_of(model: ModelArrays, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For arc lengths ``s`` (B,) [m]: (k (B,) the last ring starting at or before s,
    on_beam (B,) bool: s lies on beam k past ring k's end, frac (B,): offset into ring k
    [m] or fraction of beam k)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, model.length)
    start = model.ring_start
    end = start + model.ring_length
    k = np.clip(np.searchsorted(start, s, side="right") - 1, 0, model.n_beams)
    on_beam = (s > end[k]) & (k < model.n_beams)
    kb = np.minimum(k, model.n_beams - 1)
    beam_len = start[np.minimum(kb + 1, model.n_beams)] - end[kb]
    frac = np.where(
        on_beam,
        (s - end[k]) / np.where(beam_len > 0, beam_len, 1.0),
        np.minimum(s - start[k], model.ring_length[k]),
    )
    return k, on_beam, frac


def backbone_frames(
    model: ModelArrays, result: StaticsResult, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`backbone_frames_reference` compiled (:func:`ccrobot.estimation._kernels.
    frames_along`; the per-candidate loop of a few candidates is numpy-overhead bound)."""
    s = np.asarray(s, dtype=float).reshape(-1)
    B = s.size
    n = model.n_beams
    tips = np.asarray(result.T_base_beam_tip).reshape(B, n, 4, 4)
    bases = np.asarray(result.T_base_beam_base).reshape(B, n, 4, 4)
    point = np.empty((B, 3))
    rot = np.empty((B, 3, 3))
    frames_along(
        model.ring_start, model.ring_length, n, float(model.length), s, tips, bases, point, rot
    )
    return point, rot


def backbone_frames_reference(
    model: ModelArrays, result: StaticsResult, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Backbone point (B, 3) [m] and section rotation (B, 3, 3) at arc length ``s`` (B,)
    of a batch result of B cases (case b at ``s[b]``); the rotation is the containing
    ring's frame, with the ring frame's twist (on a beam: the axis interpolated between the
    beam's faces, ring k's x axis made normal to it)."""
    s = np.asarray(s, dtype=float).reshape(-1)
    B = s.size
    n = model.n_beams
    tips = np.asarray(result.T_base_beam_tip).reshape(B, n, 4, 4)
    bases = np.asarray(result.T_base_beam_base).reshape(B, n, 4, 4)
    rings = np.empty((B, n + 1, 4, 4))
    rings[:, 0] = np.eye(4)
    rings[:, 1:] = tips
    k, on_beam, frac = ring_of(model, s)
    b = np.arange(B)
    Tk = rings[b, k]
    p_ring = Tk[:, :3, 3] + Tk[:, :3, 2] * np.where(on_beam, 0.0, frac)[:, None]
    kb = np.minimum(k, n - 1)
    p0 = bases[b, kb, :3, 3]
    p1 = tips[b, kb, :3, 3]
    p_beam = p0 + (p1 - p0) * np.where(on_beam, frac, 0.0)[:, None]
    point = np.where(on_beam[:, None], p_beam, p_ring)
    # on a beam the section turns from the base face's to the tip face's orientation: the
    # rotation of the nearer face, its axis replaced by the interpolated one
    R0 = bases[b, kb, :3, :3]
    R1 = tips[b, kb, :3, :3]
    f = np.where(on_beam, frac, 0.0)
    z = R0[:, :, 2] * (1 - f)[:, None] + R1[:, :, 2] * f[:, None]
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    xk = Tk[:, :3, 0]  # ring k's x axis (material angles are measured in ring k's frame)
    x = xk - z * np.sum(xk * z, axis=1, keepdims=True)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    Rb = np.stack([x, np.cross(z, x), z], axis=-1)
    rot = np.where(on_beam[:, None, None], Rb, Tk[:, :3, :3])
    return point, rot


def cable_wrench_matrix(result: StaticsResult, entry_directions: np.ndarray) -> np.ndarray:
    """W (6, 8): the wrench [F; M about the base origin] that a unit tension of each cable
    puts on what the F/T sensor carries: d_a at the cable's base entry p_a (the first cable
    node), so that the sensed wrench without a contact is W @ T (docs/model.md section 7)."""
    pts = np.asarray(result.cable_points)
    p = pts.reshape(-1, *pts.shape[-3:])[0, :, 0, :]  # (8, 3) base entries (fixed in the base)
    d = np.asarray(entry_directions, dtype=float)
    return np.concatenate([d.T, np.cross(p, d).T], axis=0)


def wrench_to_base(R: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """A wrench w (6,) [N, N m] in a frame at rotation R (3, 3) and origin p (3,) [m] of the
    base, about that origin, as a base-frame wrench about the base origin: F = R f,
    M = R m + p x F (the point transform, written out; :func:`wrench_adjoint` is its matrix)."""
    F0, F1, F2 = (R @ w[:3]).tolist()  # (the cross product on Python floats: the same
    M0, M1, M2 = (R @ w[3:]).tolist()  # float64 arithmetic as numpy's scalars, faster)
    p0, p1, p2 = np.asarray(p, dtype=float).tolist()
    return np.array(
        [
            F0,
            F1,
            F2,
            M0 + (p1 * F2 - p2 * F1),
            M1 + (p2 * F0 - p0 * F2),
            M2 + (p0 * F1 - p1 * F0),
        ]
    )


def wrench_adjoint(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(6, 6): :func:`wrench_to_base` as a matrix, [[R, 0], [[p]x R, R]] (a covariance maps
    as Ad C Ad')."""
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    px = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    Ad[3:, :3] = px @ R
    return Ad
