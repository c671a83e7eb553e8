"""The weighted method's per-candidate priors of one batch, in a few array operations.

The tracking scores each batch of B candidates (3 to 8 of them) with three priors per
candidate: the backbone position's standard deviation (:meth:`~ccrobot.estimation.
NoiseModel.position_std`, from the shapes' bend levers and turns, :func:`~ccrobot.estimation.
noise.bend_lever` and :func:`~ccrobot.estimation.noise.bend_turn`), and the tangential
force's Gaussian part and friction cone (:meth:`~ccrobot.estimation.NoiseModel.
tangential_prior`). Composed from those functions they took about 40 numpy calls on arrays
of B elements per batch, each a microsecond or two whatever its size. Here the two sums over
the notches are the same ``einsum`` calls on the same operands, and the rest, elementwise,
runs on Python floats in the same order of operations (IEEE arithmetic: x * x for numpy's
square, the same additions left to right, a minimum that keeps numpy's NaN): the same numbers,
bit for bit (``tests/estimation/test_priors.py`` holds both to each other).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["candidate_priors", "tip_position_std", "tip_weights"]

_INF = math.inf


def _minimum(a: float, b: float) -> float:
    """``np.minimum`` of two floats: NaN when either is NaN."""
    if a != a or b != b:
        return math.nan
    return b if b < a else a


def _position_std(noise, s: list, lever: list, turn: list, radius: float) -> list:
    """:meth:`NoiseModel.position_std` of floats (the same operations in the same order)."""
    base = noise.position_model**2  # (a Python float's power, as there)
    rel, bend = noise.position_model_rel, noise.position_bend_rel
    out = []
    if radius > 0.0:
        cone = noise.tangential_cone()
        for x, lv, t in zip(s, lever, turn, strict=True):
            a, b = rel * x, bend * lv
            var = base + a * a + b * b
            r = radius * _minimum(cone, t)
            out.append(math.sqrt(var + r * r / 3.0))
    else:
        for x, lv in zip(s, lever, strict=True):
            a, b = rel * x, bend * lv
            out.append(math.sqrt(base + a * a + b * b))
    return out


def candidate_priors(
    noise,
    s: np.ndarray,
    theta: np.ndarray,
    touch: np.ndarray | None,
    beam_mid: np.ndarray,
    tip_face: float,
    force: float,
    radius: float,
    free: bool,
    surface_point: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position std (B,) [m], tangential prior's std (B,) [N], its cone (B,) [N]) of B
    candidates at ``s`` (B,) [m] whose solved shapes have the notch angles ``theta`` (B, N)
    [rad]: the tracking's priors, equal bit for bit to

    - ``noise.position_std(s, bend_lever(s, theta, beam_mid), side, radius)`` with ``side``
      the turn since the touch-down shape ``touch`` (N,) [rad] (``bend_turn(s, theta -
      touch, beam_mid)``; None: from the base), 0 on the end face (s >= ``tip_face``);
      ``surface_point``: ``noise.position_std(s, lever)`` (the friction's lever in the
      wrench model instead);
    - ``noise.tangential_prior(s >= tip_face, force, turn)`` for a force of about
      ``force`` [N]; ``free`` False (a known load direction): inf and 0 (its own prior
      holds it).
    """
    s = np.asarray(s, dtype=float)
    col = s.reshape(-1, 1)
    lever = np.einsum("bj,bj->b", np.abs(theta), np.maximum(col - beam_mid, 0.0)).tolist()
    turned = theta if touch is None else theta - touch
    turn = np.einsum("bj,bj->b", np.abs(turned), (col > beam_mid).astype(float)).tolist()
    sl = s.tolist()
    face = [x >= tip_face for x in sl]
    if surface_point:
        pos = _position_std(noise, sl, lever, turn, 0.0)
    else:
        side = [0.0 if e else t for e, t in zip(face, turn, strict=True)]
        pos = _position_std(noise, sl, lever, side, radius)
    B = len(sl)
    if not free:
        return np.array(pos), np.full(B, _INF), np.zeros(B)
    side_sd = noise.tangential_std() * force + 1e-6
    if noise.friction_coefficient == 0.0:
        return np.array(pos), np.array([_INF if e else side_sd for e in face]), np.zeros(B)
    face_sd = noise.tangent_model * force + 1e-6
    cone = noise.tangential_cone()
    tan = [face_sd if e else side_sd for e in face]
    width = [force if e else _minimum(cone, t) * force for e, t in zip(face, turn, strict=True)]
    return np.array(pos), np.array(tan), np.array(width)


def tip_weights(length: float, beam_mid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The notches' weights (1, N) of :func:`~ccrobot.estimation.noise.bend_lever` and
    :func:`~ccrobot.estimation.noise.bend_turn` at the tip, s = ``length`` [m]: the same for
    every shape (:func:`tip_position_std`)."""
    col = np.asarray([float(length)], dtype=float).reshape(-1, 1)
    mid = np.asarray(beam_mid, dtype=float)
    return np.maximum(col - mid, 0.0), (col > mid).astype(float)


def tip_position_std(noise, theta: np.ndarray, length: float, weights, radius: float) -> float:
    """``noise.position_std_of_shapes([length], theta[None], beam_mid, radius)[0]`` of one
    shape's notch angles ``theta`` (N,) [rad] (the tip's position error, the turn counted
    from the base; :func:`~ccrobot.estimation.tipface.face_reach`), ``weights`` the
    :func:`tip_weights` of ``length`` and the notches: the same number, bit for bit."""
    arm, beyond = weights
    a = np.abs(np.asarray(theta, dtype=float)[None, :])
    lever = np.einsum("bj,bj->b", a, arm).tolist()
    turn = np.einsum("bj,bj->b", a, beyond).tolist()
    return _position_std(noise, [float(length)], lever, turn, radius)[0]
