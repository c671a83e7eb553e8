"""The tip's end face beside the side: two hypotheses for a load near the tip
(docs/perception.md, step 2, "Side or end face").

A load near the tip acts either on the tube's side at some arc length s (a continuum of
sites; the friction cone holds its tangential force) or on the tip's end face (one site; its
direction free). A Bayesian comparison of a discrete site against a continuum weighs each by
its prior mass: the side's is a density in arc length, the end face's a mass. Nothing says
where on the robot's surface a contact falls, so the prior is uniform over the surface's
area: per unit arc length the side has its circumference 2 pi R, the end face its disc
pi R^2, the mass of R / 2 of side (:func:`end_face_mass`; 0.875 mm on the 3.5 mm tube).

The candidates an update has scored sample the posterior (:func:`hypothesis_weights`): each
side candidate carries the arc length of its cell (half-way to its neighbours, the robot's
ends bounding the outer ones), the end face R / 2, each times its likelihood exp(-Delta
cost / (2 r)) (r the reduced chi^2 when above 1, as for the interval). Neither hypothesis
is taken for the other: the force reported is the posterior mixture's mean and covariance
(:func:`mixture`: each hypothesis' force and covariance, the side's with its spread over its
candidates, weighted by the two posterior masses), and the interval of s reaches the tip
while the end face keeps 5 % or more of the posterior (a 95 % region then holds it).
"""

from __future__ import annotations

import numpy as np

from ccrobot.estimation._kernels import face_masses, face_mixture

__all__ = [
    "FACE_LEVEL",
    "at_tip",
    "end_face_mass",
    "face_reach",
    "hypothesis_weights",
    "mixture",
    "side_cells",
    "side_or_face",
    "with_face",
]

FACE_LEVEL = 0.05  # posterior mass of the end face from which a 95 % region holds it


def end_face_mass(outer_diameter: float) -> float:
    """Prior mass of the tip's end face in arc length of side [m]: the end face's area
    pi R^2 over the side's area per unit length 2 pi R (a prior uniform over the robot's
    surface), R = ``outer_diameter`` / 2 [m]."""
    return 0.25 * float(outer_diameter)


def side_cells(s: np.ndarray, length: float) -> np.ndarray:
    """Arc length [m] of each side candidate's cell (``s`` (B,) [m], ascending, distinct):
    from half-way to the neighbour before to half-way to the one after; the outer cells as
    wide as their inner half, within [0, ``length``] (one candidate: 0, no quadrature)."""
    s = np.asarray(s, dtype=float)
    if s.size < 2:
        return np.zeros(s.size)
    mid = 0.5 * (s[1:] + s[:-1])
    lo = np.concatenate([[max(2.0 * s[0] - mid[0], 0.0)], mid])
    hi = np.concatenate([mid, [min(2.0 * s[-1] - mid[-1], length)]])
    return hi - lo


def hypothesis_weights(
    s: np.ndarray,
    cost: np.ndarray,
    ok: np.ndarray,
    birge: float,
    tip_face: float,
    length: float,
    face_mass: float,
) -> tuple[np.ndarray, float]:
    """Posterior weights (B,) of the scored candidates ``s`` (B,) [m] (any order; ``cost``
    (B,) their -2 log-likelihood, ``ok`` (B,) the usable ones) as samples of the two
    hypotheses, and the end face's share of the whole (0 when it is not among them). The
    side candidates (s < ``tip_face``) carry their :func:`side_cells`, the end face
    ``face_mass`` [m]; likelihoods tempered by ``birge`` (>= 1)."""
    s = np.asarray(s, dtype=float)
    ok = np.asarray(ok, dtype=bool) & np.isfinite(cost)
    face = ok & (s >= tip_face)
    side = np.flatnonzero(ok & ~face)
    mass = np.zeros(s.size)
    order = side[np.argsort(s[side], kind="stable")]
    mass[order] = side_cells(s[order], length)
    mass[face] = face_mass / max(int(np.count_nonzero(face)), 1)
    if not np.any(mass > 0):
        return mass, 0.0
    best = float(np.min(np.where(mass > 0, cost, np.inf)))
    w = np.where(mass > 0, np.exp(-0.5 * (np.where(ok, cost, best) - best) / birge), 0.0) * mass
    w = w / w.sum()
    return w, float(w[face].sum())


def mixture(w_face: float, side, face) -> tuple[np.ndarray, np.ndarray]:
    """Mean (3,) [N] and covariance (3, 3) [N^2] of the mixture of two hypotheses' forces:
    ``side`` and ``face`` each (mean (3,), covariance (3, 3)), the end face's weight
    ``w_face`` in [0, 1]: the weighted means, the weighted covariances plus
    w (1 - w) d d' (d the two means' difference)."""
    (Fs, Cs), (Ff, Cf) = side, face
    w = float(w_face)
    d = np.asarray(Ff, float) - np.asarray(Fs, float)
    F = (1.0 - w) * np.asarray(Fs, float) + w * np.asarray(Ff, float)
    C = (
        (1.0 - w) * np.asarray(Cs, float)
        + w * np.asarray(Cf, float)
        + w * (1.0 - w) * np.outer(d, d)
    )
    return F, 0.5 * (C + C.T)


def face_reach(robot, noise, theta=None, beam_mid=None) -> float:
    """How far from the tip [m] a side track has the end face scored beside it: the side's
    systematic offset from the end face, the tube's radius R (``robot``: a
    :class:`~ccrobot.robot.Robot`, its ``outer_diameter`` / 2), plus three sigma of the
    backbone's position error at the tip, the prior's own (``noise``: a
    :class:`~ccrobot.estimation.NoiseModel`, its
    :meth:`~ccrobot.estimation.NoiseModel.position_std_of_shapes` at s = L of the shape
    whose notch angles are ``theta`` (N,) [rad], the notches' mid arc lengths ``beam_mid``
    (N,) [m]: its bend lever, and the friction's lever on the surface with the tangent's
    turn counted from the base, at least the side candidates' own, whose turn counts from
    the touch-down; None: the base terms alone). The offset: a load F on the end
    face's centre and the same force on the side d proximal of the tip, pushing on a point
    R off the backbone, differ in their moment
    by (R F_t - d |F_n|) (F_t along the tip's tangent, F_n across it), which the side's
    fit takes up with its site and its force's axial component (the summed tension error
    hides it; the friction cone bounds it): the side's sites for an end-face load lie of
    the order of R proximal of the tip (docs/perception.md, "Side or end face")."""
    L = np.array([float(robot.length)])
    R = 0.5 * float(robot.outer_diameter)
    if theta is None:
        sigma = float(noise.position_std(L)[0])
    else:
        th = np.asarray(theta, dtype=float)[None, :]
        sigma = float(noise.position_std_of_shapes(L, th, beam_mid, R)[0])
    return R + 3.0 * sigma


def with_face(est, score, cache, tip_face: float, length: float, reach: float):
    """A tracked estimate ``est`` (the tracking's (x, lo, hi, i, slots, scores, sigma))
    with the end face (s = ``length``) added to its window's candidates when the interval
    ends within ``reach`` [m] of the tip and the window lacks it (``score``: the update's
    window scorer, which takes the end face from the update's ``cache`` when an earlier
    window solved it); as it was otherwise, or when the update's budget cannot hold it."""
    x, lo, hi, i, slots, sc, sig = est
    if hi < length - reach or np.any(cache.arc_length[slots] >= tip_face):
        return est
    got = score(np.array([length]))
    if got is None:
        return est
    slots = list(slots) + list(got[0])
    return (x, lo, hi, i, slots, cache.window(slots), sig)


def at_tip(score, length: float):
    """The estimate (x, lo, hi, i, slots, scores, sigma) of a load known to hang from the
    tip (``ContactEstimator(load_site="tip")``): the end face's candidate (s = ``length``
    [m]) alone, scored by the update's window scorer ``score``, the location known (s =
    ``length``, interval [length, length], sigma 0); None when the budget cannot hold
    its solve or it did not converge. With the site known the side-or-face comparison has
    nothing to weigh: the force is the end face's GLS force with its covariance."""
    got = score(np.array([float(length)]))
    if got is None or not bool(got[1].converged[0]):
        return None
    slots, sc = got
    return (float(length), float(length), float(length), 0, list(slots), sc, 0.0)


def side_or_face(s, sc, birge: float, tip_face: float, length: float, face_mass: float):
    """The posterior mixture of the two hypotheses over the candidates ``s`` (B,) [m]
    scored ``sc`` (:class:`~ccrobot.estimation.locate.Scores` fields): (force (3,) [N],
    covariance (3, 3) [N^2], the end face's share, gain (3, 6): the map from the contact
    wrench to that force, for the force-only path), the side's force that of its best
    candidate with its covariance plus its spread over the side candidates (their
    posterior weights, :func:`hypothesis_weights`), the end face's its own, the two
    weighed by :func:`mixture`; None unless the end face and two or more side candidates
    are among them.

    Compiled (:func:`~ccrobot.estimation._kernels.face_masses` and
    :func:`~ccrobot.estimation._kernels.face_mixture`, numpy's exp between them: the numpy
    of a few candidates cost ~0.1 ms an update); ``tests/estimation/test_compiled_update.py``
    holds it to the numpy reference, bit for bit."""
    s = np.asarray(s, dtype=float)
    cost = np.asarray(sc.cost, dtype=float)
    ok = np.asarray(sc.converged, dtype=bool)
    B = s.size
    mass, arg = np.empty(B), np.empty(B)
    tip_face, length = float(tip_face), float(length)
    if not face_masses(s, cost, ok, tip_face, length, float(face_mass), float(birge), mass, arg):
        return None
    F, C, G = np.empty(3), np.empty((3, 3)), np.empty((3, 6))
    w_face = face_mixture(np.exp(arg), mass, s, cost, ok, tip_face, sc.force, sc.force_cov,
                          sc.gain, F, C, G)  # fmt: skip
    if w_face < 0.0:  # (the side's weights sum to no more than 0)
        return None
    return F, C, w_face, G
