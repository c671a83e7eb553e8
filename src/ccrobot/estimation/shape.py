"""The robot's shape from the measured cable tensions: a :class:`ccrobot.frames.Stage`.

:class:`ShapeStage` solves the statics (``ccrobot.statics.Solver``) for ``frame.tension``,
warm-started from the previous converged solution; :class:`ShapeResult` is what it returns
(status: :class:`ccrobot.statics.Status`, the solver's code set).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ccrobot.frames import Frame
from ccrobot.robot import Robot
from ccrobot.statics import Solver

__all__ = ["ShapeResult", "ShapeStage"]

#: ``ShapeResult.status`` when the tensions were not usable (no solve ran).
NO_SOLVE = -1


@dataclass(frozen=True, eq=False)
class ShapeResult:
    """One shape estimate (SI, base frame).

    Attributes
    ----------
    time : float
        Time of its frame, s.
    status : int
        ``ccrobot.statics.Status`` of the solve (0 converged); -1 when no solve ran.
    valid : bool
        Converged from finite tensions.
    reason : str
        Why not valid ("" when valid).
    T_base_tip : ndarray (4, 4)
    iterations : int
    ring_position : ndarray (R, 3) or None
        Base, each beam tip, tip [m] (``full_output``).
    cable_points : ndarray (8, P, 3) or None
        Cable paths [m] (``full_output``).
    """

    time: float
    status: int
    valid: bool
    reason: str
    T_base_tip: NDArray[np.float64]
    iterations: int = 0
    ring_position: NDArray[np.float64] | None = None
    cable_points: NDArray[np.float64] | None = None

    def as_row(self) -> dict:
        """The tip pose, status and validity (the shape's fields of the ``estimate`` stream)."""
        return {"T_base_tip": self.T_base_tip, "status": self.status, "valid": self.valid}


_NAN44 = np.full((4, 4), np.nan)
_NAN44.flags.writeable = False


class ShapeStage:
    """The shape from ``frame.tension`` (8,) [N] by a warm-started statics solve.

    Parameters
    ----------
    robot : Robot
    tol : float
        Solver tolerance (rad / relative); 1e-8 is far below the sensing noise.
    max_iter : int
        Iteration cap per solve (bounds the worst case).
    full_output : bool
        Keep backbone points and cable paths.
    """

    def __init__(
        self, robot: Robot, *, tol: float = 1e-8, max_iter: int = 60, full_output: bool = True
    ):
        self.robot = robot
        self.tol, self.max_iter, self.full_output = tol, max_iter, full_output
        # two solvers made once: continuation for a cold start only
        opts = dict(tol=tol, max_iter=max_iter, full_output=full_output)
        self._cold = Solver(robot, continuation=True, **opts)
        self._warm = Solver(robot, continuation=False, **opts)
        self._x0 = None

    def reset(self) -> None:
        """Forget the warm start."""
        self._x0 = None

    def update(self, frame: Frame) -> ShapeResult:
        return self.solve(frame.time, frame.tension)

    def solve(self, time: float, tension) -> ShapeResult:
        """:meth:`update` for a time and tensions (8,) [N] without a Frame."""
        t = np.asarray(tension, dtype=float) if tension is not None else np.full(8, math.nan)
        if t.shape != (8,) or not np.isfinite(t).all():
            return ShapeResult(time, NO_SOLVE, False, "flagged tensions", _NAN44)
        x0 = self._x0
        solver = self._cold if x0 is None else self._warm
        res = solver.solve(np.maximum(t, 0.0), x0=None if x0 is None else x0.state)
        status = int(res.status)
        ok = status == 0  # Status.CONVERGED
        if ok:
            self._x0 = res
        rings = None
        if self.full_output and res.T_base_beam_tip is not None:
            rings = np.concatenate(
                [np.zeros((1, 3)), res.T_base_beam_tip[:, :3, 3], res.tip_pose[None, :3, 3]]
            )
        return ShapeResult(
            time=time,
            status=status,
            valid=ok,
            reason="" if ok else f"solve: status {status}",
            T_base_tip=np.asarray(res.tip_pose),
            iterations=int(res.iterations),
            ring_position=rings,
            cable_points=None if not self.full_output else res.cable_points,
        )
