"""The candidates one update of the weighted method has solved, for its later windows.

Within one update every candidate is solved under the same tensions, force guess and warm
start, and scored against the same wrench, so a candidate's shape and score depend on its
arc length alone. The tracking windows of an update overlap (a window that moves toward an
edge minimum by its half-width shares two of its three candidates with the one before; the
windows of a track at the tip face share the tip): :class:`CandidateCache` keeps every
candidate solved in the update, and a window solves only the candidates it does not hold, in
one batch. Batch solves are serial and case by case, and the scores are per candidate, so a
candidate taken from the cache is, bit for bit, the one a solve of the whole window would
give (``tests/estimation/test_fast_paths.py``). Candidates are matched by their arc length
rounded to :data:`MATCH` (2^-30 m, 0.93 nm): one site that two windows reach by different
sums (a moved window's (c + h) - h against c, a widened window's c - h against the narrow
one's, the tip's (L - h) + h against L) lies an ulp or two apart and is solved once, the later
window taking the earlier's shape and score (a site that close to a rounding boundary, one in
10^7, is solved twice, as before). That moves the estimates in their last bits against
solving each window's sums exactly (``reuse_candidates`` False): a candidate's shape and score
at s + 1e-17 m for those at s.

The cache is a set of slots allocated once (an update solves at most its budget of
candidates): a batch's backbone frames and scores are computed by the compiled kernels
straight into its slots (:func:`~ccrobot.estimation._kernels.frames_along`,
:func:`~ccrobot.estimation._kernels.gls_scores`), and a window is a list of slots, read as
:class:`Window` (each field gathered from the slots when first read).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ccrobot.estimation._kernels import (
    face_masses,
    face_mixture,
    frames_along,
    gls_scores,
    spread_covariance,
)
from ccrobot.estimation.locate import surface_points
from ccrobot.estimation.located_force import spread_about

if TYPE_CHECKING:
    from ccrobot.estimation.locate import Scores

__all__ = [
    "MATCH",
    "CandidateCache",
    "Shapes",
    "Window",
    "force_over_candidates",
    "warm_update_kernels",
]

#: Candidates of one update whose arc lengths round to the same multiple of this [m] are one.
MATCH = 2.0**-30
_PER_M = 2.0**30  # (1 / MATCH: x * _PER_M is exact)

_SCORE_FIELDS = ("cost", "chi2", "force", "force_cov", "point", "rotation", "converged", "gain")


class Shapes:
    """The solved ``state`` (B, N, 3), ``span_tensions`` (B, 8, J - 1) and ``tip_pose``
    (B, 4, 4) of B candidates (what the tracking keeps of a batch result)."""

    __slots__ = ("state", "span_tensions", "tip_pose")

    def __init__(self, state, span_tensions, tip_pose) -> None:
        self.state, self.span_tensions, self.tip_pose = state, span_tensions, tip_pose


class CandidateCache:
    """Shapes and scores of the candidates solved so far in one update, by arc length
    (to :data:`MATCH`), in slots.

    ``clear(capacity)`` at the start of an update (at most ``capacity`` candidates will be
    scored in it); ``score(s, result, ...)`` scores a batch ``result``
    (:class:`~ccrobot.statics.StaticsResult` of B = ``s.size`` candidates) into new slots and
    returns them; ``register(s, slots)`` lets later windows take them; ``missing(s)`` lists
    the positions of a window ``s`` (B,) [m] not held, ``slots(s)`` the slots of one whose
    every candidate is held; ``window(slots)`` reads slots as a :class:`Window`;
    ``arc_length[slots]`` their arc lengths [m].
    """

    def __init__(self) -> None:
        self._capacity = -1
        self.clear(0)

    def clear(self, capacity: int) -> None:
        if capacity > self._capacity:
            B = self._capacity = max(int(capacity), 1)
            self.cost, self.chi2 = np.empty(B), np.empty(B)
            self.force, self.force_cov = np.empty((B, 3)), np.empty((B, 3, 3))
            self.point, self.rotation = np.empty((B, 3)), np.empty((B, 3, 3))
            self.converged = np.zeros(B, dtype=bool)
            self.gain = np.empty((B, 3, 6))
            self.arc_length = np.empty(B)
        self.n = 0
        self._at: dict[int, int] = {}  # s rounded to MATCH -> slot
        self._refs: list[tuple] = []  # slot -> (batch result, index in it)

    def missing(self, s: np.ndarray) -> list[int]:
        at, new, seen = self._at, [], set()
        for j, x in enumerate(s.tolist()):
            key = round(x * _PER_M)
            if key not in at and key not in seen:  # (one of two sites of s that match)
                new.append(j)
                seen.add(key)
        return new

    def slots(self, s: np.ndarray) -> list[int]:
        at = self._at
        return [at[round(x * _PER_M)] for x in s.tolist()]

    def register(self, s: np.ndarray, slots: list[int]) -> None:
        for x, k in zip(s.tolist(), slots, strict=True):
            self._at.setdefault(round(x * _PER_M), k)

    def score(self, s, result, model, wc, cov, fhat, f2, pos_std, tan_std, cone, length,
              length_std, free_range, prior, radius=None) -> list[int]:  # fmt: skip
        """Score the B candidates ``s`` of the batch ``result`` into B new slots (the
        arguments of :func:`~ccrobot.estimation.locate.weighted_scores_of_frames`, each
        per-candidate one a float array (B,); ``radius`` (B,): the force on the
        :func:`~ccrobot.estimation.locate.surface_points`, the backbone points kept in the
        cache); the slots, in the order of ``s``."""
        B = s.size
        k0, k1 = self.n, self.n + B
        if k1 > self._capacity:
            raise ValueError(f"CandidateCache: {k1} candidates: more than its {self._capacity}")
        n = model.n_beams
        tips = np.asarray(result.T_base_beam_tip).reshape(B, n, 4, 4)
        bases = np.asarray(result.T_base_beam_base).reshape(B, n, 4, 4)
        point, rot = self.point[k0:k1], self.rotation[k0:k1]
        frames_along(
            model.ring_start, model.ring_length, n, float(model.length), s, tips, bases, point, rot
        )
        lc = np.ascontiguousarray(np.asarray(result.cable_length_change).reshape(B, -1))
        cost, chi2 = self.cost[k0:k1], self.chi2[k0:k1]
        at = point if radius is None else surface_points(point, rot, fhat, radius)
        gls_scores(at, rot, wc, cov, pos_std, fhat, f2, tan_std, cone, lc, length,
                   length_std, free_range, prior, cost, chi2, self.force[k0:k1],
                   self.force_cov[k0:k1], self.gain[k0:k1])  # fmt: skip
        ok = np.asarray(result.status).reshape(B) == 0  # (converged: Status.CONVERGED)
        self.converged[k0:k1] = ok
        self.arc_length[k0:k1] = s
        if not ok.all():  # (the scores of an unconverged candidate: inf)
            cost[~ok] = np.inf
            chi2[~ok] = np.inf
        self._refs += [(result, j) for j in range(B)]
        self.n = k1
        return list(range(k0, k1))

    def window(self, slots: list[int]) -> Window:
        return Window(self, slots)

    def ref(self, slot: int) -> tuple:
        """(batch result, index in it) of a slot: its solved shape."""
        return self._refs[slot]


class Window:
    """The scores of a window's candidates (the fields of
    :class:`~ccrobot.estimation.locate.Scores`, leading shape (B,)), each gathered from the
    cache's slots when first read (copies, never views of the slots): a window that only
    moves or widens reads its costs and nothing else. ``slots``: the window's slots.

    Slots that follow one another (a batch's own, most windows) are copied as one slice, the
    others gathered through an index array made once per window: numpy's indexing by a list
    converts the list on every read (5-10 us a field against 1-2)."""

    def __init__(self, cache: CandidateCache, slots: list[int]) -> None:
        self._cache, self.slots = cache, slots
        n = len(slots)
        k0 = slots[0] if n else 0
        if slots == list(range(k0, k0 + n)):
            self._index = slice(k0, k0 + n)
        else:
            self._index = np.array(slots, dtype=np.intp)

    def __getattr__(self, name: str):
        if name.startswith("_") or name not in _SCORE_FIELDS:
            raise AttributeError(name)
        index = self._index
        value = getattr(self._cache, name)[index]
        if type(index) is slice:  # (a copy, as the gather's)
            value = value.copy()
        self.__dict__[name] = value
        return value


def force_over_candidates(
    sc: Scores, i: int, birge: float, about: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The force (3,) [N] of candidate ``i`` and its covariance (3, 3) [N^2] with the
    location's uncertainty: candidate i's GLS covariance plus the spread of the candidates'
    profiled forces about it, each weighted by its likelihood exp(-(cost - cost_i) /
    (2 birge)) (the candidates sample the location's posterior: the window spans about one
    sigma of it, the grid the robot). That spread is what the force owes to not knowing s
    (a side contact's normal turns along the robot; near the tip a side contact and a
    free-direction load on the end face explain the wrench alike). Unconverged candidates
    are left out. ``about`` (3,) [N]: the force reported instead of candidate i's (the
    force at the location, :mod:`~ccrobot.estimation.located_force`): the spread about it
    (:func:`~ccrobot.estimation.located_force.spread_about`), returned with it."""
    ok = sc.converged & np.isfinite(sc.cost)
    if np.count_nonzero(ok) < 2:
        return sc.force[i], sc.force_cov[i]
    w = np.where(ok, np.exp(-0.5 * (sc.cost - sc.cost[i]) / birge), 0.0)
    w = w / w.sum()
    C = np.empty((3, 3))  # (the dF and the weighted sum compiled: _kernels.spread_covariance)
    spread_covariance(w, ok, sc.force, sc.force_cov, i, C)
    if about is None or np.array_equal(about, sc.force[i]):
        return sc.force[i], C
    d = np.where(ok[:, None], sc.force - sc.force[i], 0.0)
    return about, spread_about(C, w, d, about - sc.force[i])


def warm_update_kernels(model, candidate) -> None:
    """Compile (or load from numba's cache) every compiled kernel of the weighted update, with
    the argument types of an update, so that no update of a fresh process compiles (on a cold
    cache the first no-contact update compiled the backbone frames, ~1.5 s of CPU, and the
    first contact the scores with the friction cone's posterior, 5-6 s): a batch's frames
    and scores scored into an update's cache (:meth:`CandidateCache.score`; the
    search's frames and a no-contact shape's points call the frames' kernel with the same
    types) and the force's spread. ``candidate``: a one-candidate batch of
    ``Solver.solve_candidates`` at the tip (whose own kernels the caller compiled in it),
    ``model`` the solver's :class:`~ccrobot.statics.ModelArrays`. The numbers are thrown
    away (``tests/estimation/test_compile_history.py``: no update of a fresh process
    compiles)."""
    cache = CandidateCache()
    cache.clear(1)
    one = np.ones(1)
    cache.score(np.array([float(model.length)]), candidate, model, np.zeros(6), np.eye(6),
                np.array([1.0, 0.0, 0.0]), 1.0, one, one, one, np.full(8, np.nan), np.ones(8),
                0.5, np.zeros((3, 3)))  # fmt: skip
    spread_covariance(np.zeros(2), np.ones(2, dtype=bool), np.zeros((2, 3)), np.zeros((2, 3, 3)),
                      0, np.empty((3, 3)))  # fmt: skip
    # the side-or-face mixture (tipface.side_or_face)
    s, cost, ok = np.array([0.0, 0.5, 1.0]), np.zeros(3), np.ones(3, dtype=bool)
    mass, arg = np.empty(3), np.empty(3)
    face_masses(s, cost, ok, 1.0, 1.0, 0.1, 1.0, mass, arg)
    face_mixture(np.exp(arg), mass, s, cost, ok, 1.0, np.zeros((3, 3)), np.zeros((3, 3, 3)),
                 np.zeros((3, 3, 6)), np.empty(3), np.empty((3, 3)), np.empty((3, 6)))  # fmt: skip
