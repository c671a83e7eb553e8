"""The loop's two processing stages: gauge counts -> tensions, tensions -> an estimate.

* :class:`TensionStage` - the ``ccrobot.sensing`` calibration stepped one sample at a time
  (:class:`ccrobot.sensing.TensionEstimator`), tared once over the first rest window
  (samples with ``known_state``, or the first ``tare_duration`` of the calibration): until
  the tare is done its tensions are marked untared and the estimate is invalid.
* :class:`Estimator` - the pluggable estimate stage: ``step(time, tension, reading)`` returns
  an :class:`Estimate`. Two: :class:`ShapeFromTensions`, the robot's shape by
  ``ccrobot.statics.solve`` from the measured tensions, warm-started from the previous
  solution; and :class:`ContactFromTensions`, the contact estimator
  (``ccrobot.estimation.ContactEstimator``, or anything with its ``update(frame)``) on the
  loop's frame: contact force, location band and tip pose.

An estimate is ``valid`` only when its inputs were valid (every tension finite, tare done)
and its solve converged; the loop also marks it invalid in the safe state. Never a stale or
non-converged estimate presented as a good one.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ccrobot.frames import Frame
from ccrobot.robot import Robot
from ccrobot.sensing import (
    Calibration,
    TensionEstimator,
    features_from_volts,
    flags_from_counts,
    offset_from_known_state,
    voltage_from_counts,
)

__all__ = [
    "TARE_STRIDE",
    "ContactFromTensions",
    "Estimate",
    "Estimator",
    "ShapeFromTensions",
    "TensionStage",
]

#: The tare solves for the offsets on every TARE_STRIDE-th rest sample.
TARE_STRIDE = 10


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
    status, iterations : int
        Solver status (0 converged) and iterations; -1 when no solve ran.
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
    """

    time: float
    valid: bool
    reason: str
    tension: NDArray[np.float64]
    T_base_tip: NDArray[np.float64] | None = None
    ring_position: NDArray[np.float64] | None = None
    cable_points: NDArray[np.float64] | None = None
    status: int = -1
    iterations: int = 0
    contact_force: NDArray[np.float64] | None = None
    contact_s: tuple | None = None
    contact: object | None = None
    fresh: bool = True

    def invalidated(self, reason: str) -> Estimate:
        """This estimate marked invalid for ``reason`` (the pose kept for display only; no
        contact force: an invalid force is never shown)."""
        return Estimate(
            self.time, False, reason, self.tension, self.T_base_tip, self.ring_position,
            self.cable_points, self.status, self.iterations, None, None, self.contact,
            self.fresh,
        )  # fmt: skip


class TensionStage:
    """Gauge counts -> cable tensions [N] with the calibration and a start-of-run tare.

    Parameters
    ----------
    cal : Calibration
    known_tension : array_like, shape (8,), optional
        Cable tensions at the rest state, N (default: the calibration's).
    tare_duration : float, optional
        Length of the tare window, s (default the calibration's ``tare_duration``).
    background : bool
        Solve the tare (~0.1 s) on a worker thread: the loop keeps its period, its estimates
        invalid until the offsets are applied (for real-time backends). False (default):
        inside the step that closes the window, deterministic (replay, fast simulation).
    """

    def __init__(
        self,
        cal: Calibration,
        known_tension=None,
        tare_duration: float | None = None,
        *,
        background: bool = False,
    ):
        self.calibration = cal
        self.estimator = TensionEstimator(cal)
        self.known_tension = None if known_tension is None else np.asarray(known_tension, float)
        self.tare_duration = cal.tare_duration if tare_duration is None else float(tare_duration)
        self.tared = False
        self.offset = np.zeros(cal.n_channels)
        self._t0: float | None = None
        self._buf_t: list[float] = []
        self._buf_c: list[np.ndarray] = []
        self._buf_s: list[np.ndarray] = []
        self.tare_error = ""
        self.background = bool(background)
        self._worker = None
        self._result = None

    def step(self, time: float, counts, status, known_state: bool | None = None):
        """Tensions (n_channels,) for one gauge sample, N (NaN: flagged sample).

        ``known_state`` (the sample's rest flag; None: unknown, taken as rest) decides
        which samples the tare uses: the first rest window, up to ``tare_duration`` long.
        """
        if not self.tared:
            rest = known_state is None or bool(known_state)
            if rest:
                if self._t0 is None:
                    self._t0 = time
                self._buf_t.append(time)
                self._buf_c.append(np.asarray(counts, dtype=float))
                self._buf_s.append(np.asarray(status))
            if (
                self._worker is None
                and self._buf_t
                and (not rest or time - self._t0 >= self.tare_duration)
            ):
                self._start_tare()
            if self._result is not None:
                self._finish_tare()
        return self.estimator.step(counts, time, status)

    def _start_tare(self) -> None:
        """Solve the tare on a worker thread (~0.1 s) so the loop keeps its period; the
        offsets are applied by the loop thread at the first sample after it is done."""
        c = np.array(self._buf_c)
        s = np.array(self._buf_s, dtype=np.uint16)
        t = np.array(self._buf_t)
        self._t0, self._buf_t, self._buf_c, self._buf_s = None, [], [], []

        def work():
            self._result = self._tare(t, c, s)

        if self.background:
            self._worker = threading.Thread(target=work, name="tare", daemon=True)
            self._worker.start()
        else:
            self._worker = True
            work()

    def _finish_tare(self) -> None:
        off, error = self._result
        self._result, self._worker = None, None
        if off is None:
            self.tare_error = error  # the next rest window tries again
            return
        self.offset = off
        self.estimator.set_offset(off)
        self.tared = True

    def _tare(self, t, c, s):
        """(offsets, None) from the rest window, or (None, why): ``ccrobot.sensing.drift``'s
        tare, the Newton solve on every ``TARE_STRIDE``-th sample (the mean offset is the same
        to the noise; ~0.1 s instead of ~1 s)."""
        if t.size < 2:
            return None, "tare window shorter than two samples"
        cal = self.calibration
        valid = flags_from_counts(c, s) == 0
        feats = features_from_volts(cal.features, voltage_from_counts(c), t, None, valid)
        usable = np.flatnonzero(np.all(valid, axis=1))
        if usable.size == 0:
            return None, "no usable gauge sample in the tare window"
        off, _ = offset_from_known_state(cal, feats[usable[::TARE_STRIDE]], self.known_tension)
        return off, None


class Estimator(abc.ABC):
    """The pluggable estimate stage (the shape, or the contact estimator)."""

    #: Whether the loop writes the log's ``estimate`` stream (the contact estimator's
    #: fields) from this stage's estimates.
    logs_estimate_stream = False
    #: Whether the work runs beside the loop (a worker thread or process): ``step`` is then
    #: only a hand-over, which the live loop never skips.
    runs_beside_the_loop = False

    @abc.abstractmethod
    def step(self, time: float, tension: NDArray[np.float64], reading) -> Estimate:
        """An estimate from one reading's tensions (8,) [N]; never raises for bad input:
        returns an invalid :class:`Estimate` with the reason."""

    def reset(self) -> None:
        """Forget warm-start state (after a safe state or a gap)."""
        return None  # optional: nothing to do by default

    def close(self) -> None:
        """Release threads or resources (the loop's owner calls it after the run)."""
        return None  # optional: nothing to do by default

    def untared(self, time: float, reading) -> Estimate | None:
        """Called instead of :meth:`step` while the tension stage is not tared yet (the
        first rest window): an invalid estimate (reason ``"untared"``) or None (the loop
        makes one). An estimator with its own tare over the rest window (the contact
        estimator's F/T bias) sees those readings here."""
        return None


class ShapeFromTensions(Estimator):
    """The loop's shape stage: :class:`ccrobot.estimation.ShapeStage` (a warm-started
    statics solve of the measured tensions) scheduled by the runtime.

    Parameters
    ----------
    robot : Robot
    tol, max_iter, full_output
        As :class:`ccrobot.estimation.ShapeStage`.
    """

    def __init__(
        self, robot: Robot, *, tol: float = 1e-8, max_iter: int = 60, full_output: bool = True
    ):
        from ccrobot.estimation.shape import ShapeStage

        self.robot = robot
        self.stage = ShapeStage(robot, tol=tol, max_iter=max_iter, full_output=full_output)

    def reset(self) -> None:
        self.stage.reset()

    def step(self, time: float, tension, reading=None) -> Estimate:
        r = self.stage.solve(time, tension)
        t = np.asarray(tension, dtype=float)
        if r.status == -1:  # no solve ran
            return Estimate(time, False, r.reason, t)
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
        )


class ContactFromTensions(Estimator):
    """The contact estimator as the loop's estimate stage.

    Adapts any object with ``update(frame) -> ContactEstimate`` (the interface of
    ``ccrobot.estimation.ContactEstimator``: it takes a :class:`ccrobot.frames.Frame` and
    never raises for a bad sample) to :class:`Estimator`: each reading's frame is passed on
    with the loop's calibrated, tared tensions in ``frame.tension`` (the gauge counts and
    the F/T wrench stay as read), and the result fills :class:`Estimate`: ``valid`` and
    ``reason`` are the contact estimator's, ``contact_force`` its force (when valid),
    ``contact_s`` its location band (when it reports a contact with a finite band),
    ``T_base_tip``, ``status``, and ``contact`` the whole result (logged as the ``estimate``
    stream).

    Parameters
    ----------
    estimator : object with ``update(frame)``
        E.g. ``ccrobot.estimation.ContactEstimator(robot)``.
    rest_tension : array_like (8,), optional
        The cable tensions at the rest state [N]: the tension stage's tare target. While the
        tension stage is still taring (its first rest window), the contact estimator gets
        the rest-window frames with these tensions, so that it can tare the F/T bias over
        the same window (its own tare needs ``known_state`` frames, which are over by the
        time the tensions are tared); the published estimates stay invalid (``untared``).
        None: the contact estimator sees no frame before the tensions are tared.

    worker : {None, "thread", "process"}
        Where the contact estimator runs. None (default): inline on every frame,
        deterministic (replay, fast simulation). ``"thread"``: a worker thread on the
        newest frame; ``"process"``: a child process (``estimator`` is then a
        :class:`ccrobot.runtime.contact_worker.ProcessWorker`), sent the newest frame
        whenever it is idle - for real-time loops, since one update costs milliseconds
        against the loop's 1 ms period (a thread still holds the loop's GIL for most of
        it; the process does not). Either way older frames are dropped (:attr:`skipped`),
        each published estimate is the newest finished one with the time of the frame it
        was made from (``Estimate.time``), invalid ("contact estimate ... ms old") once that
        frame is older than ``max_age_s``, and invalid ("pending") before the first.
    max_age_s : float
        With a worker: the oldest frame a valid published contact estimate may come from, s.

    Notes
    -----
    An exception from ``update`` (which the interface rules out) is caught and gives an
    invalid estimate with the exception in ``reason``: one bad sample must not stop the
    loop (the watchdogs decide about the rig).
    """

    logs_estimate_stream = True  # the loop writes the log's ``estimate`` stream from it

    def __init__(self, estimator, *, rest_tension=None, worker: str | None = None,
                 max_age_s: float = 0.050):  # fmt: skip
        if worker not in (None, "thread", "process"):
            raise ValueError(
                f"ContactFromTensions: worker = {worker!r}: None, 'thread' or 'process'"
            )
        if worker == "process":
            from ccrobot.runtime.contact_worker import ProcessWorker

            if not isinstance(estimator, ProcessWorker):
                raise TypeError("ContactFromTensions: worker='process' takes a ProcessWorker")
        elif not callable(getattr(estimator, "update", None)):
            raise TypeError(
                f"ContactFromTensions: {type(estimator).__name__} has no update(frame) method"
            )
        if not (isinstance(max_age_s, int | float) and 0 < max_age_s <= 10):
            raise ValueError(
                f"ContactFromTensions: max_age_s = {max_age_s!r}: must be in (0, 10] s"
            )
        self.estimator = estimator
        self.rest_tension = None
        if rest_tension is not None:
            r = np.asarray(rest_tension, dtype=float)
            if r.shape != (8,) or not np.all(np.isfinite(r)):
                raise ValueError(
                    f"ContactFromTensions: rest_tension = {rest_tension!r}: must be 8 finite "
                    "tensions (N)"
                )
            self.rest_tension = r
        self.max_age_s = float(max_age_s)
        self.worker = worker
        self.runs_beside_the_loop = worker is not None
        self.updates = 0  #: contact estimator updates run
        self.skipped = 0  #: frames replaced by a newer one before the worker took them
        self._pending = None  # (time, tension, frame): the newest frame for the worker
        self._done = None  # (tension, ContactEstimate or Exception): the newest result
        self._published = None  # the result published last (a new one is fresh)
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = None
        if worker == "thread":
            self._thread = threading.Thread(target=self._work, name="contact-estimator",
                                            daemon=True)  # fmt: skip
            self._thread.start()

    def wait_ready(self, timeout: float = 120.0) -> bool:
        """Process mode: block until the child has built its estimator (call before the
        loop: the estimator's F/T tare needs the first rest window)."""
        if self.worker == "process":
            ok = self.estimator.wait_ready(timeout)
            if not ok:
                raise RuntimeError(
                    f"contact estimator process not ready: {self.estimator.error or 'timeout'}"
                )
        return True

    def close(self) -> None:
        """Stop the worker thread or process."""
        if self.worker == "process":
            self.estimator.close()
        if self._thread is not None:
            self._stop.set()
            self._wake.set()
            self._thread.join(timeout=5.0)
            self._thread = None

    def untared(self, time: float, reading) -> Estimate | None:
        if self.rest_tension is None or reading is None:
            return None
        fr = reading.frame
        if fr.known_state is not None and not fr.known_state:
            return None  # not the rest window
        est = self.step(time, self.rest_tension, reading)
        return Estimate(est.time, False, "untared", est.tension, status=est.status,
                        contact=est.contact)  # fmt: skip

    def reset(self) -> None:
        r = getattr(self.estimator, "reset", None)
        if callable(r):
            r()
        self._done = None

    def _frame(self, time, t, reading):
        if reading is not None:
            return dataclasses.replace(reading.frame, tension=t)
        return Frame(time=float(time), tension=t)

    def _update(self, frame):
        try:
            return self.estimator.update(frame)
        except Exception as e:  # noqa: BLE001 - the loop must go on (see Notes)
            return e
        finally:
            self.updates += 1

    def _work(self) -> None:
        """The worker thread: the contact estimator on the newest frame, over and over."""
        while not self._stop.is_set():
            self._wake.wait(0.1)
            self._wake.clear()
            item, self._pending = self._pending, None
            if item is None:
                continue
            time, t, frame = item
            self._done = (time, t, self._update(frame))

    def step(self, time: float, tension, reading=None) -> Estimate:
        t = np.asarray(tension, dtype=float)
        try:
            frame = self._frame(time, t, reading)
        except Exception as e:  # noqa: BLE001 - a frame the schema refuses: not this loop's end
            return Estimate(time, False, f"contact estimator raised {type(e).__name__}: {e}", t)
        if self.worker is None:
            return self._estimate(time, t, self._update(frame))
        if self.worker == "thread":
            if self._pending is not None:
                self.skipped += 1
            self._pending = (time, t, frame)  # drop-old: the worker takes the newest
            self._wake.set()
        else:
            pw = self.estimator
            got = pw.poll()
            if got is not None:
                self._done = got
                self.updates += 1
            if pw.error is not None:
                return Estimate(time, False, f"contact estimator process: {pw.error}", t)
            if not pw.submit((time, t, frame)):
                self.skipped += 1  # the child is busy: this frame is dropped
        done = self._done
        if done is None:
            return Estimate(time, False, "contact estimate pending", t, fresh=False)
        fresh = done is not self._published  # a result not published before
        self._published = done
        t_est, t_used, ce = done
        age = time - t_est
        est = self._estimate(t_est, t_used, ce)
        if not fresh:
            est = dataclasses.replace(est, fresh=False)
        if est.valid and age > self.max_age_s:
            return est.invalidated(
                f"contact estimate {age * 1e3:.1f} ms old > {self.max_age_s * 1e3:.0f} ms"
            )
        return est

    @staticmethod
    def _estimate(time, t, ce) -> Estimate:
        """The :class:`Estimate` of one contact estimator result (made at ``time``)."""
        if isinstance(ce, Exception):
            return Estimate(time, False, f"contact estimator raised {type(ce).__name__}: {ce}", t)
        valid = bool(ce.valid)
        force = np.asarray(ce.force, dtype=float) if valid else None
        band = None
        if valid and bool(ce.contact):
            lo, hi = float(ce.s_low), float(ce.s_high)
            if math.isfinite(lo) and math.isfinite(hi):
                band = (lo, hi)
        return Estimate(
            time=time,
            valid=valid,
            reason="" if valid else (str(ce.reason) or f"contact estimator: status {ce.status}"),
            tension=t,
            T_base_tip=None if ce.T_base_tip is None else np.asarray(ce.T_base_tip),
            status=int(ce.status),
            contact_force=force,
            contact_s=band,
            contact=ce,
        )


def is_finite_pose(T) -> bool:
    return T is not None and bool(np.all(np.isfinite(T))) and not math.isnan(float(T[3, 3]))
