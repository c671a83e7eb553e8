"""Strokes solved with capstan friction with memory, in batches: no per-frame Python loop.

Friction with memory chains the frames of a stroke: frame n starts from the span tensions of
frame n - 1 (``Solver.solve(previous=...)``). Solved one frame after the other (as Table 2
scores the models) a stroke costs one Python call per frame. :func:`solve_strokes` solves the
same chain as a fixed point over the whole batch (Jacobi sweeps): every frame is solved with
the span tensions its predecessor had in the last sweep, and a frame is solved again only
while its predecessor's span tensions still change. Sweep 0 solves every frame by the paper's
law in its commanded direction (or from span tensions given by the caller, e.g. the last fit
evaluation's); a sticking span carries its tension on one frame per sweep, so the sweeps needed
are the longest run of frames over which a change still propagates, each sweep a batch of the
frames still moving. At the fixed point every frame satisfies the sequential recursion, so the
result equals the frame-by-frame solve (``tests/identify``: to 1e-9 m at the tip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccrobot.statics import Solver

__all__ = ["StrokeSolution", "solve_strokes"]

#: Span-tension change [N] below which a frame's memory is taken as settled.
SPAN_TOL = 1e-9
MAX_SWEEPS = 400


@dataclass(frozen=True, eq=False)
class StrokeSolution:
    """Per frame (n,): tip poses (n, 4, 4) [m], states (n, N, 3), span tensions
    (n, 8, J - 1) [N], status (n,), the number of sweeps and of frame solves, and whether the
    memory settled within ``MAX_SWEEPS``."""

    tip_pose: np.ndarray
    state: np.ndarray
    span_tensions: np.ndarray
    status: np.ndarray
    sweeps: int
    frame_solves: int
    settled: bool


def _same(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """(k,) True where span tensions (k, 8, J - 1) agree within ``tol`` (NaN = NaN)."""
    d = np.abs(a - b)
    both_nan = np.isnan(a) & np.isnan(b)
    return np.all(np.where(both_nan, True, d <= tol), axis=(1, 2))


def solve_strokes(
    solver: Solver,
    tensions,
    *,
    start,
    tip_force=None,
    unloading=None,
    x0=None,
    spans0=None,
    span_tol: float = SPAN_TOL,
    max_sweeps: int = MAX_SWEEPS,
) -> StrokeSolution:
    """Solve frames (n,) of one or more strokes with friction with memory, batch by batch.

    Parameters
    ----------
    solver : Solver
        Built with ``full_output=True`` (the span tensions carry the memory).
    tensions : (n, 8) proximal tensions [N], frames in time order per stroke.
    start : (n,) bool
        True at the first frame of each stroke: solved by the loading law, no memory (as the
        first frame of a sequential solve with ``previous=None``).
    tip_force : (n, 3) or (3,), optional, dead tip force [N].
    unloading : (n,) bool, optional
        The friction direction of sweep 0 (the commanded direction); default loading.
    x0 : (n, N, 3), optional, warm start.
    spans0 : (n, 8, J - 1), optional
        Span tensions to start the chain from instead of sweep 0 (a nearby solution).
    """
    t = np.asarray(tensions, dtype=float)
    n = len(t)
    start = np.asarray(start, dtype=bool)
    if start.shape != (n,) or (n and not start[0]):
        raise ValueError(
            f"start has shape {start.shape}, first {start[:1]}: must be (n,) = "
            f"({n},) bools, True at frame 0"
        )
    tf = None if tip_force is None else np.broadcast_to(np.asarray(tip_force, float), (n, 3))
    unl = np.zeros(n, bool) if unloading is None else np.asarray(unloading, bool) & ~start

    def run(idx, previous=None, unl_idx=False, x=None):
        kw = {} if tf is None else {"tip_force": tf[idx]}
        if previous is None:
            return solver.solve(t[idx], unloading=unl_idx, x0=x, **kw)
        return solver.solve(t[idx], previous=previous, x0=x, **kw)

    solves = 0
    if spans0 is None:
        r = run(np.arange(n), unl_idx=unl, x=x0)
        solves += n
        tip, state, spans, status = (
            np.array(r.tip_pose),
            np.array(r.state),
            np.array(r.span_tensions),
            np.array(r.status),
        )
        todo = np.flatnonzero(~start)
    else:
        spans = np.array(spans0, dtype=float)
        tip = np.zeros((n, 4, 4))
        state = np.array(x0, dtype=float) if x0 is not None else np.zeros((n, solver.n_beams, 3))
        status = np.zeros(n, dtype=np.int64)
        first = np.flatnonzero(start)
        r = run(first, x=None if x0 is None else state[first])
        solves += len(first)
        tip[first], state[first], spans[first], status[first] = (
            r.tip_pose,
            r.state,
            r.span_tensions,
            r.status,
        )
        todo = np.arange(n)[~start]
    sweeps = 0
    while todo.size and sweeps < max_sweeps:
        sweeps += 1
        r = run(todo, previous=spans[todo - 1], x=state[todo])
        solves += len(todo)
        changed = ~_same(np.asarray(r.span_tensions), spans[todo], span_tol)
        tip[todo], state[todo], spans[todo], status[todo] = (
            r.tip_pose,
            r.state,
            r.span_tensions,
            r.status,
        )
        nxt = todo[changed] + 1
        nxt = nxt[nxt < n]
        todo = nxt[~start[nxt]]
    return StrokeSolution(tip, state, spans, status, sweeps, solves, todo.size == 0)
