"""Re-acquisition spread over updates (docs/perception.md, step 2): when the track is lost,
the grid's candidates are solved a chunk per update (first the points nearest the lost
track, or a coarse pass over the whole length for a new contact; then the points nearest
the best so far), and the shapes solved so far are kept and scored again against each new
frame; the update reports ``SEARCHING`` with the best candidate so far until the grid's rule
can decide (:meth:`ccrobot.estimation.tracking.WeightedTracking._from_grid`), then the
grid's estimate. The work of an update stays bounded by the chunk, whatever the grid's
size."""

from __future__ import annotations

import numpy as np

__all__ = ["GridSearch", "search_order"]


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
