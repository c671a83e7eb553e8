"""The contact force at the estimated location, from the forces of the candidates around it.

Each candidate location s_j has its own GLS force F_j (the force that best explains the
wrench with the contact at s_j): the force depends on where the contact is (the moments'
lever, the side contact's normal turn along the robot). The tracking's location is the
vertex x of the parabola through the scores of three candidates (or the grid's), not a
candidate: the force at x is the quadratic (Lagrange) interpolation of the forces of the
candidate nearest the vertex and its two neighbours, and so is its GLS gain (the map from
the contact wrench to the force is linear in the F_j). A location on a candidate, or one
without a converged neighbour on each side, keeps that candidate's force.

The force's covariance carries the location's uncertainty as the likelihood-weighted spread
of the candidates' forces (:func:`~ccrobot.estimation.candidates.force_over_candidates`):
a spread about the force reported, the interpolated one (:func:`spread_about`), not about
the nearest candidate's, whose offset from the interpolated force would otherwise count as
error (its square adds to the spread, widening the region along the force's slope in s).
"""

from __future__ import annotations

import numpy as np

__all__ = ["force_at_location", "lagrange_weights", "spread_about"]


def lagrange_weights(s: np.ndarray, x: float) -> np.ndarray:
    """(3,) weights of the quadratic through the three distinct abscissae ``s`` (3,) [m]
    at ``x`` [m]: sum_j w_j f(s_j) is the parabola's value at x (they sum to 1)."""
    s0, s1, s2 = (float(v) for v in s)
    return np.array(
        [
            (x - s1) * (x - s2) / ((s0 - s1) * (s0 - s2)),
            (x - s0) * (x - s2) / ((s1 - s0) * (s1 - s2)),
            (x - s0) * (x - s1) / ((s2 - s0) * (s2 - s1)),
        ]
    )


def force_at_location(s: np.ndarray, force: np.ndarray, gain, ok: np.ndarray, i: int, x: float):
    """(force (3,) [N], gain (3, 6) or None) at the location ``x`` [m] from B candidates at
    ``s`` (B,) [m] with forces ``force`` (B, 3), GLS gains ``gain`` (B, 3, 6) (None: none)
    and ``converged`` flags ``ok`` (B,): the interpolation through candidate ``i`` and its
    nearest converged neighbour on each side when x lies between those two (module notes);
    candidate i's own otherwise."""
    si = float(s[i])
    own = (force[i], None if gain is None else gain[i])
    if not np.isfinite(x) or x == si:
        return own
    if s.shape[0] == 3 and i == 1 and ok[0] and ok[2] and s[0] < si < s[2]:
        a, b = 0, 2  # a tracking window: the vertex's candidate in the middle
    else:
        left = np.flatnonzero(ok & (s < si))
        right = np.flatnonzero(ok & (s > si))
        if not left.size or not right.size:
            return own
        a = int(left[np.argmax(s[left])])
        b = int(right[np.argmin(s[right])])
    if not s[a] <= x <= s[b]:
        return own
    wa, wi, wb = lagrange_weights(np.array([s[a], si, s[b]]), x)
    F = wa * force[a] + wi * force[i] + wb * force[b]
    G = None if gain is None else wa * gain[a] + wi * gain[i] + wb * gain[b]
    return F, G


def spread_about(C: np.ndarray, w: np.ndarray, offset: np.ndarray, about: np.ndarray) -> np.ndarray:
    """(3, 3) [N^2] a covariance ``C`` (3, 3) that holds the spread sum_b w_b d_b d_b' of
    forces about a reference force (d_b = F_b - F_ref, ``offset`` (B, 3) [N], weights ``w``
    (B,) summing to 1), recentred on the force ``about`` - F_ref (3,) [N] away from the
    reference: sum_b w_b (d_b - a)(d_b - a)' = sum_b w_b d_b d_b' - mu a' - a mu' + a a'
    with mu = sum_b w_b d_b; ``C``'s other part (the reference's own covariance) kept.
    Positive semi-definite like the spread: it is one, about another point."""
    a = np.asarray(about, dtype=float)
    mu = np.asarray(w, dtype=float) @ np.asarray(offset, dtype=float)
    out = C - np.outer(mu, a) - np.outer(a, mu) + np.outer(a, a)
    return 0.5 * (out + out.T)
