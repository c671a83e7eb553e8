"""The loop's estimate stage: what it publishes (:class:`Estimate`) and its interface.

* :class:`Estimator` - the pluggable estimate stage: ``step(time, tension, reading)`` returns
  an :class:`Estimate`; while the tensions are not tared (the run's taring phase) the loop
  calls ``untared`` instead, and the stage marks its estimate untared in its own code set.
  Two stages: :class:`ShapeFromTensions` (here), the robot's shape by a warm-started
  statics solve of the measured tensions; and
  :class:`~ccrobot.runtime.contact_stage.ContactFromTensions`, the contact estimator on the
  loop's frame: contact force, location band and tip pose.
* The tensions come from :class:`~ccrobot.runtime.tension.TensionStage` (calibration and
  tare).

An estimate is ``valid`` only when its inputs were valid (every tension finite, tare done)
and its solve converged; the loop also marks it invalid in the safe state. Never a stale or
non-converged estimate presented as a good one. Each stage's ``status`` is in its own code
set (:attr:`Estimator.status_codes`; docs/conventions.md, "One code set per stream").
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from ccrobot.robot import Robot
from ccrobot.runtime.tension import TARE_STRIDE, TensionStage

__all__ = [
    "NO_RESULT",
    "TARE_STRIDE",
    "Estimate",
    "Estimator",
    "ShapeFromTensions",
    "TensionStage",
    "status_codes",
]

#: ``Estimate.status`` when the stage made no result for the reading (no gauge sample yet,
#: pending, no solve ran): the same in every stage's code set.
NO_RESULT = -1


def status_codes(stage: str) -> type[IntEnum] | None:
    """The code set of ``Estimate.status`` for an estimate stage's name (None: unknown).

    >>> status_codes("shape").__name__, status_codes("contact").__name__
    ('Status', 'EstimateStatus')
    """
    if stage == "shape":
        from ccrobot.statics import Status

        return Status
    if stage == "contact":
        from ccrobot.estimation import EstimateStatus

        return EstimateStatus
    return None


@dataclass(frozen=True, eq=False)
class Estimate:
    """What the estimate stage publishes for one reading (SI, base frame).

    Attributes
    ----------
    time : float
        Time of the reading it was made from, s (backend clock).
    valid : bool
        False: do not use (``reason`` says why).
    reason : str
        Empty when valid; else "untared", "flagged tensions", "solve: diverged",
        "safe state: <fault>", ...
    tension : ndarray, shape (8,)
        Cable tensions used, N (NaN: flagged).
    T_base_tip : ndarray, shape (4, 4) or None
        Estimated tip pose.
    ring_position : ndarray, shape (R, 3) or None
        Backbone points: base, each beam tip, tip [m] (for the view).
    cable_points : ndarray, shape (8, P, 3) or None
        Cable paths [m] (for the view).
    status : int
        The estimate stage's own code (:attr:`Estimator.status_codes`, named by
        :attr:`stage`): ``ccrobot.Status`` for ``"shape"`` (0 converged),
        ``ccrobot.estimation.EstimateStatus`` for ``"contact"`` (0 ok, 1 no contact, 2
        untared, ...); :data:`NO_RESULT` (-1) when the stage made no result for this
        reading (no gauge sample yet, pending, no solve ran). Never a code of another set.
    iterations : int
        Solver iterations (the shape stage; 0 otherwise).
    contact_force : ndarray, shape (3,) or None
        Estimated contact force on the robot, base frame [N] (:class:`ContactFromTensions`;
        None from the shape estimate, and in the safe state).
    contact_s : tuple (s_low, s_high) or None
        Arc-length band of the contact location [m] (None: no contact, or not located).
    contact : object or None
        The contact estimator's own result (``ccrobot.estimation.ContactEstimate``: force,
        force_std, s, s_low, s_high, theta, contact, observable, T_base_tip, status, valid,
        reason) for the log and the view; None from the shape estimate.
    fresh : bool
        True when the estimate stage made this estimate for this reading; False when a
        worker's or a skipped reading's newest estimate is published again, or none was
        made ("pending"): the loop counts only fresh ones (``estimates_valid``,
        ``estimate_rate_hz``).
    stage : str
        The estimate stage that made it (:attr:`Estimator.stage`: ``"shape"`` or
        ``"contact"``): whose code set :attr:`status` is ("" : unknown).
    force_only : bool
        True when :attr:`contact_force` is this reading's own force from the contact
        estimator's force-only path between two full estimates (its band and pose are the
        newest full estimate's; not fresh): :class:`ContactFromTensions`.
    """

    time: float
    valid: bool
    reason: str
    tension: NDArray[np.float64]
    T_base_tip: NDArray[np.float64] | None = None
    ring_position: NDArray[np.float64] | None = None
    cable_points: NDArray[np.float64] | None = None
    status: int = -1  # NO_RESULT
    iterations: int = 0
    contact_force: NDArray[np.float64] | None = None
    contact_s: tuple | None = None
    contact: object | None = None
    fresh: bool = True
    stage: str = ""
    force_only: bool = False

    @property
    def status_name(self) -> str:
        """The name of :attr:`status` in its stage's code set (``"no_result"`` for -1)."""
        if self.status == NO_RESULT:
            return "no_result"
        codes = status_codes(self.stage)
        try:
            return codes(self.status).name.lower() if codes is not None else str(self.status)
        except ValueError:
            return f"unknown ({self.status})"

    def invalidated(self, reason: str) -> Estimate:
        """This estimate marked invalid for ``reason`` (the pose kept for display only; no
        contact force: an invalid force is never shown)."""
        return Estimate(
            self.time, False, reason, self.tension, self.T_base_tip, self.ring_position,
            self.cable_points, self.status, self.iterations, None, None, self.contact,
            self.fresh, self.stage,
        )  # fmt: skip


class Estimator(abc.ABC):
    """The pluggable estimate stage (the shape, or the contact estimator).

    It knows nothing of the run's phases beyond being told: while the tension stage tares,
    the loop calls :meth:`untared` instead of :meth:`step`, and the stage returns an invalid
    estimate marked untared in its own code set.
    """

    #: The stage's name in ``Estimate.stage`` and the log's ``meta.estimate``.
    stage = ""
    #: Whether the loop writes the log's ``estimate`` stream (the contact estimator's
    #: fields) from this stage's estimates.
    logs_estimate_stream = False
    #: Whether the work runs beside the loop (a worker thread or process): ``step`` is then
    #: only a hand-over, which the live loop never skips.
    runs_beside_the_loop = False
    #: ``Estimate.status`` of the estimates made while the tensions are not tared.
    untared_status = NO_RESULT

    @property
    def status_codes(self) -> type[IntEnum] | None:
        """The code set of this stage's ``Estimate.status`` (:func:`status_codes`)."""
        return status_codes(self.stage)

    @abc.abstractmethod
    def step(self, time: float, tension: NDArray[np.float64], reading) -> Estimate:
        """An estimate from one reading's tensions (8,) [N]; never raises for bad input:
        returns an invalid :class:`Estimate` with the reason."""

    def observe(self, time: float, tension: NDArray[np.float64], reading) -> None:
        """A tared reading the loop does not estimate (decimated, or skipped while the live
        loop is behind): a stage that estimates from the mean of the readings since its last
        estimate takes it here (cheap, never raises); nothing by default."""
        return None  # optional: nothing to do by default

    def reset(self) -> None:
        """Forget warm-start state (after a safe state or a gap)."""
        return None  # optional: nothing to do by default

    def close(self) -> None:
        """Release threads or resources (the loop's owner calls it after the run)."""
        return None  # optional: nothing to do by default

    def untared(self, time: float, tension, reading) -> Estimate:
        """Called instead of :meth:`step` while the tension stage is not tared yet (the
        run's taring phase): an invalid estimate, reason ``"untared"``, status
        :attr:`untared_status`. A stage with its own tare over the rest window (the contact
        estimator's F/T bias) sees those readings here."""
        t = np.asarray(tension, dtype=float)
        return Estimate(time, False, "untared", t, status=self.untared_status, stage=self.stage)

    def pending(self, time: float, tension, reason: str) -> Estimate:
        """The estimate published for a reading the stage made nothing for (no gauge sample
        yet, skipped before the first result): invalid, not fresh, :data:`NO_RESULT`."""
        t = _NAN8 if tension is None else np.asarray(tension, dtype=float)
        return Estimate(time, False, reason, t, fresh=False, stage=self.stage)


class ShapeFromTensions(Estimator):
    """The loop's shape stage: :class:`ccrobot.estimation.ShapeStage` (a warm-started
    statics solve of the measured tensions) scheduled by the runtime; ``status`` is the
    solver's ``ccrobot.Status`` (-1: no solve ran, also while untared).

    Parameters
    ----------
    robot : Robot
    tol, max_iter, full_output
        As :class:`ccrobot.estimation.ShapeStage`.
    """

    stage = "shape"

    def __init__(
        self, robot: Robot, *, tol: float = 1e-8, max_iter: int = 60, full_output: bool = True
    ):
        from ccrobot.estimation.shape import ShapeStage

        self.robot = robot
        self.solver = ShapeStage(robot, tol=tol, max_iter=max_iter, full_output=full_output)

    def reset(self) -> None:
        self.solver.reset()

    def step(self, time: float, tension, reading=None) -> Estimate:
        r = self.solver.solve(time, tension)
        t = np.asarray(tension, dtype=float)
        if r.status == NO_RESULT:  # no solve ran
            return Estimate(time, False, r.reason, t, stage=self.stage)
        return Estimate(
            time=time,
            valid=r.valid,
            reason=r.reason,
            tension=t,
            T_base_tip=r.T_base_tip,
            ring_position=r.ring_position,
            cable_points=r.cable_points,
            status=r.status,
            iterations=r.iterations,
            stage=self.stage,
        )


_NAN8 = np.full(8, np.nan)
_NAN8.flags.writeable = False


def __getattr__(name: str):
    # ContactFromTensions lives in its own module (which imports this one)
    if name == "ContactFromTensions":
        from ccrobot.runtime.contact_stage import ContactFromTensions

        return ContactFromTensions
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
