"""Re-acquisition spread over updates (docs/perception.md, step 2): when the track is lost,
the grid's candidates are solved a chunk per update (first the points nearest the lost
track, or a coarse pass over the whole length for a new contact; then the points nearest
the best so far), and the shapes solved so far are kept and scored again against each new
frame; the update reports ``SEARCHING`` with the best candidate so far until the grid's rule
can decide (:meth:`GridReacquisition._from_grid`), then the
grid's estimate. The work of an update stays bounded by the chunk, whatever the grid's
size."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation.candidates import Shapes
from ccrobot.estimation.locate import interval_from_profile, parabola
from ccrobot.estimation.result import ContactEstimate, EstimateStatus

__all__ = ["CHI2_95", "GridReacquisition", "GridSearch", "search_order"]

CHI2_95 = 3.841  # Delta chi^2 of a 95 % interval on one parameter


def search_order(n: int, chunk: int) -> np.ndarray:
    """The grid's indices 0..n-1 in the order a search solves them, ``chunk`` per update:
    every stride-th point counted from the tip end first (stride = ceil(n / chunk)), then the
    points beside those, so that the first update covers the whole length coarsely, the tip
    included (where a tip load sits).

    >>> search_order(7, 3).tolist()
    [6, 3, 0, 5, 2, 4, 1]
    """
    stride = -(-n // chunk)
    return np.concatenate([np.arange(n - 1 - r, -1, -stride) for r in range(stride)])


class GridSearch:
    """The candidates of one re-acquisition solved so far: their backbone frames and cable
    length changes (to score them against a later frame) and their shapes (the warm start
    of the track it ends in). Buffers are allocated once, on the first chunk.

    Attributes
    ----------
    s : ndarray (G,)
        The grid [m].
    n_done : int
        Candidates solved in this search (0: none running).
    point, rot, length_change, converged, state, span_tensions, tip_pose : ndarray
        Per grid candidate (G, ...): backbone point [m] and section rotation at it, the
        model's cable length changes (8,) [m], converged, the solved state, the span
        tensions and the tip pose (valid where solved in this search).
    """

    def __init__(self, s: np.ndarray, chunk: int) -> None:
        self.s = np.asarray(s, dtype=float)
        self.chunk = int(chunk)
        self._coarse = search_order(self.s.size, self.chunk)
        self.order = self._coarse
        self._solved = np.zeros(self.s.size, dtype=bool)
        self.point = None
        self.n_done = 0

    @property
    def running(self) -> bool:
        return self.n_done > 0

    @property
    def complete(self) -> bool:
        return self.n_done >= self.s.size

    def reset(self, near: float | None = None) -> None:
        """End the search: the next chunk starts a new one, in the coarse order, or with
        the ``chunk`` grid points nearest ``near`` [m] first (a track just lost there)."""
        self.n_done = 0
        self._solved[:] = False
        if near is None:
            self.order = self._coarse
        else:
            first = np.argsort(np.abs(self.s - near), kind="stable")[: self.chunk]
            left = np.ones(self.s.size, dtype=bool)
            left[first] = False
            rest = self._coarse[left[self._coarse]]
            self.order = np.concatenate([first, rest])

    def focus(self, near: float) -> None:
        """Solve the grid points left in order of their distance to ``near`` [m] (the best
        candidate so far): coarse, then fine around it."""
        rest = self.order[self.n_done :]
        rest = rest[np.argsort(np.abs(self.s[rest] - near), kind="stable")]
        self.order = np.concatenate([self.order[: self.n_done], rest])

    def next_chunk(self, k: int) -> np.ndarray:
        """The next (at most) ``k`` grid indices to solve."""
        k = max(min(k, self.s.size - self.n_done), 0)
        return self.order[self.n_done : self.n_done + k]

    def store(self, idx: np.ndarray, point, rot, result) -> None:
        """Keep the candidates ``idx`` of a batch ``result`` (their frames ``point`` (B, 3)
        and ``rot`` (B, 3, 3))."""
        B = idx.size
        state = np.asarray(result.state).reshape(B, *np.shape(result.state)[-2:])
        span = np.asarray(result.span_tensions).reshape(B, *np.shape(result.span_tensions)[-2:])
        if self.point is None:
            G = self.s.size
            self.point = np.empty((G, 3))
            self.rot = np.empty((G, 3, 3))
            self.length_change = np.empty((G, np.shape(result.cable_length_change)[-1]))
            self.converged = np.zeros(G, dtype=bool)
            self.state = np.empty((G, *state.shape[1:]))
            self.span_tensions = np.empty((G, *span.shape[1:]))
            self.tip_pose = np.empty((G, 4, 4))
        self.point[idx] = point
        self.rot[idx] = rot
        self.length_change[idx] = np.asarray(result.cable_length_change).reshape(B, -1)
        self.converged[idx] = np.asarray(result.converged).reshape(B)
        self.state[idx] = state
        self.span_tensions[idx] = span
        self.tip_pose[idx] = np.asarray(result.tip_pose).reshape(B, 4, 4)
        self._solved[idx] = True
        self.n_done += B

    def solved(self) -> np.ndarray:
        """The grid indices solved so far, ascending."""
        return np.flatnonzero(self._solved)


class GridReacquisition:
    """The grid's estimate and the SEARCHING estimate of a re-acquisition (a mixin of
    :class:`~ccrobot.estimation.tracking.WeightedTracking`: ``self._gain`` is the
    estimator's)."""

    def _from_grid(self, srch, done, sc, dof):
        """The grid's estimate (x, lo, hi, i, shapes, scores, sigma) from the candidates
        ``done`` (ascending grid indices) solved so far, scored ``sc``; None while the rest of
        the grid could still change it. Before the grid is complete, the best candidate must
        lie in a run of solved neighbours in which the profile rises by the interval's level
        on both sides (or that reaches the robot's end): the grid's rule then gives the same
        location and interval as on the whole grid unless a lower minimum lies elsewhere."""
        j = int(sc.cost.argmin())
        birge = max(1.0, float(sc.chi2[j]) / dof)
        level = CHI2_95 * birge
        a, b = j, j  # the run of solved grid neighbours around the best, as positions in done
        while a > 0 and done[a - 1] == done[a] - 1:
            a -= 1
        while b < done.size - 1 and done[b + 1] == done[b] + 1:
            b += 1
        if not srch.complete:
            c = sc.cost
            left = done[a] == 0 or np.any(c[a:j] - c[j] > level)
            right = done[b] == srch.s.size - 1 or np.any(c[j + 1 : b + 1] - c[j] > level)
            if not (left and right):
                return None
        s = srch.s[done[a : b + 1]]  # the run: the grid's rule on it
        cost = sc.cost[a : b + 1]
        i = j - a
        x = s[i]
        sig = srch.s[1] - srch.s[0]
        if 0 < i < s.size - 1:
            x0, curv = parabola(s[i - 1 : i + 2], cost[i - 1 : i + 2])
            if math.isfinite(x0):
                x = min(max(x0, s[i - 1]), s[i + 1])
                sig = math.sqrt(birge / curv)
        lo, hi = interval_from_profile(s, cost, i, level)
        # (the scores of every candidate solved: the force's spread over them)
        shapes = Shapes(srch.state[done], srch.span_tensions[done], srch.tip_pose[done])
        return (x, min(lo, x), max(hi, x), j, shapes, sc, sig)

    def _searching(self, time, wc, cov, srch, done, sc) -> ContactEstimate:
        """A SEARCHING estimate: the force and location of the best candidate solved so far
        (scored ``sc`` against this frame), no interval; the step-1 force while none has
        converged (or none was solved: ``sc`` None)."""
        if sc is not None and np.any(sc.converged):
            j = int(sc.cost.argmin())
            F, Fcov, self._gain = sc.force[j], sc.force_cov[j], sc.gain[j]
            x, tip = float(srch.s[done[j]]), srch.tip_pose[done[j]]
        else:
            F, Fcov, x, tip, self._gain = wc[:3], cov[:3, :3], math.nan, None, None
        return ContactEstimate(
            time,
            F,
            np.sqrt(np.maximum(np.diag(Fcov), 0.0)),
            s=x,
            contact=True,
            T_base_tip=np.full((4, 4), np.nan) if tip is None else tip,
            status=int(EstimateStatus.SEARCHING),
            valid=True,
            reason=f"searching: {srch.n_done} of {srch.s.size} candidates",
            residual_force=wc[:3],
            force_cov=Fcov,
        )
