"""How far a side contact's force may lean from the surface normal: the normal-contact prior.

A body that presses the tube's side (a probe, a tissue wall) pushes along the surface normal
where it touches down; afterwards the tube turns under it (the stroke, and the press's own
deflection: near the tip by tens of degrees at half a newton) while the body keeps its
direction, so the force leans from the section's current normal by the angle the tangent
has turned since the touch-down, until the friction cone's edge: a contact transmits at most
mu times its normal force tangentially (sin(lean) <= mu / sqrt(1 + mu^2)). So the force has no component along an axis a
(:func:`prior_axis_of_touchdown`): the tangent at touch-down while the force is inside the
cone, the current tangent turned back toward it by the friction angle once it slips; the
prior is a . F ~ N(0, (sigma |F|)^2) with

    sigma = hypot(tangent_model, contact_lean_onset, turn_model_rel x turn)

(``NoiseModel``: the shape's angle error, the lean at the touch-down, the model's error of
the turn), ``turn`` the angle between the tangent at the candidate arc length on the shape
solved just before the touch-down and on the candidate's own shape. Without that shape (a
contact present since the tare) the current tangent and the constant
:meth:`~ccrobot.estimation.NoiseModel.tangential_std` stand in.
"""

from __future__ import annotations

import numpy as np

from ccrobot.estimation.geometry import ring_of
from ccrobot.estimation.noise import NoiseModel
from ccrobot.statics import ModelArrays

__all__ = ["lean_std_of_turn", "normal_prior", "prior_axis_of_touchdown", "tangents_along"]


def tangents_along(
    model: ModelArrays, tips: np.ndarray, bases: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """Unit backbone tangents (B, 3) [base frame] at arc lengths ``s`` (B,) [m] of one solved
    shape given by its beams' tip and base faces ``tips``, ``bases`` (N, 4, 4): a ring's axis
    (the tip face of the beam before it; the base frame's for ring 0), on a notch beam the
    axis interpolated between its faces (the rule of
    :func:`~ccrobot.estimation.geometry.backbone_frames`)."""
    s = np.asarray(s, dtype=float).reshape(-1)
    n = model.n_beams
    k, on_beam, frac = ring_of(model, s)
    ring_z = np.vstack([[0.0, 0.0, 1.0], tips[:, :3, 2]])  # (N + 1, 3)
    kb = np.minimum(k, n - 1)
    f = np.where(on_beam, frac, 0.0)[:, None]
    z_beam = bases[kb, :3, 2] * (1.0 - f) + tips[kb, :3, 2] * f
    z = np.where(on_beam[:, None], z_beam, ring_z[k])
    return z / np.linalg.norm(z, axis=1, keepdims=True)


def lean_std_of_turn(noise: NoiseModel, turn: np.ndarray) -> np.ndarray:
    """Standard deviation (B,) of a side contact's force along its prior's axis
    (:func:`prior_axis_of_touchdown`) per newton [-] for the tangent's ``turn`` (B,) [rad]
    since the touch-down: the shape's angle error, the lean at the touch-down and the
    model's error of that turn (``turn_model_rel`` of it), in quadrature.

    >>> nz = NoiseModel(tangent_model=0.03, contact_lean_onset=0.04, turn_model_rel=0.2)
    >>> np.round(lean_std_of_turn(nz, np.array([0.0, 0.5])), 4)
    array([0.05  , 0.1118])
    """
    t = noise.turn_model_rel * np.abs(np.asarray(turn, dtype=float))
    return np.sqrt(noise.tangent_model**2 + noise.contact_lean_onset**2 + t * t)


def prior_axis_of_touchdown(
    noise: NoiseModel, t_onset: np.ndarray, t_now: np.ndarray, force_guess: np.ndarray
) -> np.ndarray:
    """The axes a (B, 3) along which a side contact's force has no component (a . F = 0),
    for the tangents ``t_onset`` (B, 3) at touch-down and ``t_now`` (B, 3) on the candidates'
    shapes and the force's direction ``force_guess`` (3,).

    The body pushes along the touch-down's normal n0 (the force guess's part across
    ``t_onset``): inside the friction cone of the current normal the force is along n0, so
    a = ``t_onset``; outside it the force lies on the cone's edge nearest n0,
    F ~ n + mu sgn(t . n0) t (n: n0's part across the current tangent t), so
    a = (t - mu sgn(t . n0) n) / sqrt(1 + mu^2): the current tangent turned back toward the
    touch-down's by the friction angle. A force guess along the tangent (no n0): the
    current tangent.

    >>> t0, t1 = np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.5, 0.75**0.5]])
    >>> a = prior_axis_of_touchdown(NoiseModel(), t0, t1, np.array([0.0, -1.0, 0.0]))
    >>> np.round(a @ (np.array([0.0, -0.75**0.5, 0.5]) - 0.17 * t1[0]), 12)  # on the edge
    array([0.])
    """
    t0 = np.asarray(t_onset, dtype=float)
    t = np.asarray(t_now, dtype=float)
    f = np.asarray(force_guess, dtype=float)
    n0 = f[None, :] - np.einsum("bi,i->b", t0, f)[:, None] * t0
    m0 = np.linalg.norm(n0, axis=1, keepdims=True)
    if not np.all(m0 > 0):
        return t.copy()
    n0 = n0 / m0
    lean = np.einsum("bi,bi->b", t, n0)  # the push direction's part along the tangent now
    mu = noise.friction_coefficient
    n = n0 - lean[:, None] * t
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    edge = np.abs(lean) > mu / np.sqrt(1.0 + mu * mu)
    slid = (t - (mu * np.sign(lean))[:, None] * n) / np.sqrt(1.0 + mu * mu)
    return np.where(edge[:, None], slid, t0)


def normal_prior(
    noise: NoiseModel, t_onset: np.ndarray, t_now: np.ndarray, force_guess: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The normal-contact prior of B side candidates: its axes (B, 3) and standard deviation
    per newton (B,) [-] (a . F ~ N(0, (sd |F|)^2)), for the tangents at touch-down
    ``t_onset`` (B, 3) and now ``t_now`` (B, 3) and the force's direction ``force_guess``.

    Two contacts bound the lean: a body that keeps its direction since the touch-down
    (:func:`prior_axis_of_touchdown`: the lean grows with the turn up to the friction cone)
    and one whose force follows the surface (frictionless, or a compliant body: no lean,
    the current tangent). The prior's axis lies halfway between the two (their bisector),
    its deviation is half the angle phi between them on top of
    :func:`lean_std_of_turn`'s: either contact lies one sigma from the middle.

    >>> t0, t1 = np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.1, 0.995]])
    >>> a, sd = normal_prior(NoiseModel(), t0, t1 / np.linalg.norm(t1), np.array([0.0, -1, 0]))
    >>> bool(abs(a[0] @ t1[0] / np.linalg.norm(t1)) > 0.99), round(float(sd[0]), 4)
    (True, 0.0686)
    """
    t = np.asarray(t_now, dtype=float)
    t0 = np.asarray(t_onset, dtype=float)
    a = prior_axis_of_touchdown(noise, t0, t, force_guess)
    mid = t + a
    mid = mid / np.linalg.norm(mid, axis=1, keepdims=True)
    phi = np.arccos(np.clip(np.einsum("bi,bi->b", t, a), -1.0, 1.0))
    turn = np.arccos(np.clip(np.einsum("bi,bi->b", t0, t), -1.0, 1.0))
    sd = np.hypot(lean_std_of_turn(noise, turn), 0.5 * np.sin(phi))
    return mid, sd
