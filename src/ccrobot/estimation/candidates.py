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
exactly (a moved window's (c + h) - h may differ from c by an ulp: then it is solved).
"""

from __future__ import annotations

import numpy as np

from ccrobot.estimation.locate import Scores

__all__ = ["CandidateCache", "Gathered", "Shapes"]

_SCORE_FIELDS = ("cost", "chi2", "force", "force_cov", "point", "rotation", "converged", "gain")
_SHAPE_FIELDS = ("state", "span_tensions", "tip_pose")


class Shapes:
    """The solved ``state`` (B, N, 3), ``span_tensions`` (B, 8, J - 1) and ``tip_pose``
    (B, 4, 4) of B candidates (what the tracking keeps of a batch result)."""

    __slots__ = _SHAPE_FIELDS

    def __init__(self, state, span_tensions, tip_pose) -> None:
        self.state, self.span_tensions, self.tip_pose = state, span_tensions, tip_pose


class CandidateCache:
    """Shapes and scores of the candidates solved so far in one update, by arc length
    (exactly).

    ``missing(s)`` lists the positions of the window ``s`` (B,) [m] not held; ``add(s,
    result, scores)`` keeps a batch (its :class:`~ccrobot.statics.StaticsResult` and
    :class:`~ccrobot.estimation.locate.Scores`); ``window(s)`` gives a window whose every
    candidate is held: its shapes and scores (two :class:`Gathered`, read as
    :class:`Shapes` and ``Scores``). ``clear()`` at the start of an update.
    """

    def __init__(self) -> None:
        self._at: dict[float, tuple[int, int]] = {}  # s -> (batch, index)
        self._batches: list[dict] = []

    def clear(self) -> None:  # (new containers: a window given out keeps its batches)
        self._at = {}
        self._batches = []

    def missing(self, s: np.ndarray) -> list[int]:
        return [j for j, x in enumerate(s.tolist()) if x not in self._at]

    def add(self, s: np.ndarray, result, scores: Scores) -> None:
        B = s.size
        batch = {f: getattr(scores, f) for f in _SCORE_FIELDS}
        for f in _SHAPE_FIELDS:
            a = np.asarray(getattr(result, f))
            batch[f] = a.reshape(B, *a.shape[-2:])
        k = len(self._batches)
        self._batches.append(batch)
        for j, x in enumerate(s.tolist()):
            self._at.setdefault(x, (k, j))

    def window(self, s: np.ndarray) -> tuple[Gathered, Gathered]:
        picks = [self._at[x] for x in s.tolist()]
        shapes = Gathered(picks, self._batches, _SHAPE_FIELDS)
        return shapes, Gathered(picks, self._batches, _SCORE_FIELDS)


class Gathered:
    """The fields of a window's candidates (as :class:`Shapes` or
    :class:`~ccrobot.estimation.locate.Scores`: the same names, leading shape (B,)), each
    gathered from the cache's batches when first read: a window that only moves or widens
    reads its costs and nothing else (copies, never views of the cache's arrays)."""

    def __init__(self, picks: list[tuple[int, int]], batches: list[dict], fields) -> None:
        self._picks, self._batches, self._fields = picks, batches, fields

    def __getattr__(self, name: str):
        if name.startswith("_") or name not in self._fields:
            raise AttributeError(name)
        picks, batches = self._picks, self._batches
        k0 = picks[0][0]
        if all(k == k0 for k, _ in picks):  # one batch: fancy indexing
            value = batches[k0][name][[j for _, j in picks]]
        else:
            value = np.stack([batches[k][name][j] for k, j in picks])
        self.__dict__[name] = value
        return value
