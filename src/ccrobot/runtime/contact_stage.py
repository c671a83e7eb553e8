"""The contact estimator as the loop's estimate stage, and its rows of the ``estimate`` stream.

:class:`ContactFromTensions` runs ``ccrobot.estimation.ContactEstimator`` (or anything with
its ``update(frame)``) on the loop's frame, inline, on a worker thread or in a child process
(:mod:`ccrobot.runtime.contact_worker`); its ``status`` is always an
``ccrobot.estimation.EstimateStatus`` code (``UNTARED`` while the tensions are not tared).
:func:`estimate_row` is the ``estimate`` stream's row of one published estimate, with every
field of ``ccrobot.frames.SCHEMA["estimate"]``.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading

import numpy as np

from ccrobot.frames import Frame
from ccrobot.runtime.estimate import Estimate, Estimator

__all__ = ["ContactFromTensions", "estimate_row"]

_NAN44 = np.full((4, 4), np.nan)
_NAN44.flags.writeable = False
_UNTARED_REASON = "tension tare at the rest state not done yet"
#: With a worker and ``average``: the most readings the worker's next update averages
#: beside its own (the newest kept): 32 ms of a 1 kHz loop, which bounds the mean's lag and
#: what one hand-over to the child process carries.
WORKER_AVERAGE_MAX = 32


def estimate_row(est: Estimate) -> dict | None:
    """The ``estimate`` stream's row of one published contact estimate (None: the contact
    estimator did not run on it): the contact estimator's result (``ContactEstimate.as_row``:
    every field of ``ccrobot.frames.SCHEMA["estimate"]``, its status in
    ``EstimateStatus``, ``UNTARED`` while the tensions were not tared), with the published
    validity (False also in the safe state). The log and ``ccrobot estimate`` on a runtime
    log write these rows."""
    ce = est.contact
    if ce is None:
        return None
    row = ce.as_row()
    row["valid"] = bool(est.valid)
    return row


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
    average : bool
        Inline (``worker`` None, default True): a tared reading the loop does not estimate
        (``run_loop(estimate_every=n)``'s decimation, or a live loop behind) goes to the
        estimator's ``observe(frame)`` (when it has one: a check and a sum, microseconds),
        so that its next update estimates from the mean of the readings since its last
        (``ccrobot.estimation.decimation``, docs/perception.md). False: the estimated
        reading alone. With a worker (default True): the readings the worker did not take
        (dropped while it was busy, or not estimated) go with the next one it takes, which it
        hands to the estimator's ``observe`` before its ``update`` (at most
        :data:`WORKER_AVERAGE_MAX`, the newest); False: the newest frame as it is.
    force_only : bool
        With a worker (default True): a frame published between full estimates carries its
        own contact force from the estimator's force-only path
        (``ccrobot.estimation.force_only``: this frame's F/T wrench and tensions at the
        newest full estimate's location, about 10 us), at its own time, with the full
        estimate's band and pose (not fresh; ``contact`` None, so the log keeps one
        ``estimate`` row per full estimate; :attr:`force_only_updates` counts them). The
        full estimate as it is when the path cannot run (an estimator without
        ``force_only_state()``, a flagged or stale F/T sample, a full estimate invalid or
        older than ``max_age_s``). False: full estimates only.

    Notes
    -----
    An exception from ``update`` (which the interface rules out) is caught and gives an
    invalid estimate with the exception in ``reason``: one bad sample must not stop the
    loop (the watchdogs decide about the rig).
    """

    stage = "contact"
    logs_estimate_stream = True  # the loop writes the log's ``estimate`` stream from it

    @property
    def untared_status(self) -> int:
        """``ccrobot.estimation.EstimateStatus.UNTARED``."""
        from ccrobot.estimation import EstimateStatus

        return int(EstimateStatus.UNTARED)

    def __init__(self, estimator, *, rest_tension=None, worker: str | None = None,
                 max_age_s: float = 0.050, force_only: bool = True,
                 average: bool = True):  # fmt: skip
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
        if not isinstance(force_only, bool):
            raise ValueError(f"ContactFromTensions: force_only = {force_only!r}: True or False")
        if not isinstance(average, bool):
            raise ValueError(f"ContactFromTensions: average = {average!r}: True or False")
        observe = getattr(estimator, "observe", None)
        # the estimator's observe(frame), inline (a worker's readings go with its next frame)
        self._observe = observe if average and worker is None and callable(observe) else None
        self.average = average
        self.observed = 0  #: readings handed to the estimator's observe (a worker's included)
        # with a worker and average: the readings since the last frame the worker took
        self._between = collections.deque(maxlen=WORKER_AVERAGE_MAX)
        self._lock = threading.Lock()  # the thread worker's hand-over
        self.max_age_s = float(max_age_s)
        self.force_only = force_only
        self.force_only_updates = 0  #: frames published with the force-only path's force
        self.worker = worker
        self.runs_beside_the_loop = worker is not None
        self.updates = 0  #: contact estimator updates run
        self.skipped = 0  #: frames replaced by a newer one before the worker took them
        self._pending = None  # (time, tension, frame): the newest frame for the worker
        # (time, tension, ContactEstimate or Exception, ForceOnlyState or None): the newest
        # result and the estimator's force-only snapshot after it
        self._done = None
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

    def untared(self, time: float, tension, reading) -> Estimate:
        """The contact stage's estimate while the tensions are not tared: status
        ``EstimateStatus.UNTARED``, invalid. With ``rest_tension``, a rest-window frame is
        passed on (with those tensions) so that the contact estimator tares its F/T bias
        over the same window; its result is kept, marked untared (the ``estimate`` stream's
        row of the rest window)."""
        t = np.asarray(tension, dtype=float)
        fr = None if reading is None else reading.frame
        rest = fr is not None and (fr.known_state is None or bool(fr.known_state))
        if self.rest_tension is None or not rest:
            return Estimate(time, False, "untared", t, status=self.untared_status,
                            stage=self.stage)  # fmt: skip
        est = self.step(time, self.rest_tension, reading)
        ce = est.contact
        if ce is not None:
            ce = dataclasses.replace(ce, status=self.untared_status, valid=False,
                                     reason=_UNTARED_REASON, T_base_tip=_NAN44)  # fmt: skip
        return Estimate(est.time, False, "untared", est.tension, status=self.untared_status,
                        contact=ce, fresh=est.fresh, stage=self.stage)  # fmt: skip

    def observe(self, time: float, tension, reading) -> None:
        """A tared reading the loop does not estimate: into the estimator's next mean
        (``average``, inline); never raises (a frame the estimator cannot use is left out
        of its mean there)."""
        if self.worker is not None:
            if self.average:
                try:
                    fr = self._frame(time, np.asarray(tension, dtype=float), reading)
                except Exception:  # noqa: BLE001 - the loop must go on
                    return
                with self._lock:
                    self._between.append(fr)
            return
        if self._observe is None:
            return
        try:
            self._observe(self._frame(time, np.asarray(tension, dtype=float), reading))
            self.observed += 1
        except Exception:  # noqa: BLE001 - the loop must go on; the next update decides
            pass

    def reset(self) -> None:
        r = getattr(self.estimator, "reset", None)
        if callable(r):
            r()
        with self._lock:
            self._between.clear()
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
        # (imported here: the child process runs contact_worker as __main__, and the
        # package must not have imported it before)
        from ccrobot.runtime.contact_worker import force_state_of, observe_all

        while not self._stop.is_set():
            self._wake.wait(0.1)
            self._wake.clear()
            with self._lock:
                item, self._pending = self._pending, None
                if item is None:
                    continue
                between = list(self._between)
                self._between.clear()
            time, t, frame = item
            self.observed += len(between)
            observe_all(self.estimator, between)
            ce = self._update(frame)
            self._done = (time, t, ce, force_state_of(self.estimator))

    def step(self, time: float, tension, reading=None) -> Estimate:
        t = np.asarray(tension, dtype=float)
        try:
            frame = self._frame(time, t, reading)
        except Exception as e:  # noqa: BLE001 - a frame the schema refuses: not this loop's end
            return Estimate(time, False, f"contact estimator raised {type(e).__name__}: {e}", t,
                            stage=self.stage)  # fmt: skip
        if self.worker is None:
            return self._estimate(time, t, self._update(frame))
        if self.worker == "thread":
            with self._lock:
                old, self._pending = self._pending, (time, t, frame)
                if old is not None:  # drop-old: the worker takes the newest ...
                    self.skipped += 1
                    if self.average:  # ... and averages the dropped one beside it
                        self._between.append(old[2])
            self._wake.set()
        else:
            pw = self.estimator
            got = pw.poll()
            if got is not None:
                self._done = got
                self.updates += 1
            if pw.error is not None:
                return Estimate(time, False, f"contact estimator process: {pw.error}", t,
                                stage=self.stage)  # fmt: skip
            between = list(self._between)
            if pw.submit((time, t, frame, between)):
                self._between.clear()
                self.observed += len(between)
            else:
                self.skipped += 1  # the child is busy: this frame is dropped ...
                if self.average:  # ... and goes with the next one it takes
                    self._between.append(frame)
        done = self._done
        if done is None:
            return Estimate(time, False, "contact estimate pending", t, fresh=False,
                            stage=self.stage)  # fmt: skip
        fresh = done is not self._published  # a result not published before
        self._published = done
        t_est, t_used, ce, state = done
        age = time - t_est
        est = self._estimate(t_est, t_used, ce)
        if not fresh:
            est = dataclasses.replace(est, fresh=False)
        if est.valid and age > self.max_age_s:
            return est.invalidated(
                f"contact estimate {age * 1e3:.1f} ms old > {self.max_age_s * 1e3:.0f} ms"
            )
        if not fresh and est.valid and self.force_only and state is not None:
            return self._with_force_only(est, state, frame, t)
        return est

    def _with_force_only(self, est: Estimate, state, frame, t) -> Estimate:
        """A frame between full estimates: the newest full estimate (valid, not too old)
        with this frame's force from the force-only path
        (``ccrobot.estimation.force_only.force_from_state`` on the estimator's snapshot
        after that estimate: this frame's wrench and tensions at the estimate's location),
        at this frame's time; the full estimate as it was when the path cannot run (a
        flagged or stale sample). Not fresh, and without the full result (``contact``
        None: the log's ``estimate`` stream keeps one row per full estimate)."""
        from ccrobot.estimation.force_only import force_from_state

        stamp = frame.stamps.get("ft", frame.time)
        if stamp is not None and math.isfinite(stamp) and frame.time - stamp > self.max_age_s:
            return est
        fo = force_from_state(state, frame)
        if not fo.valid:
            return est
        self.force_only_updates += 1
        return Estimate(
            time=frame.time,
            valid=True,
            reason="",
            tension=t,
            T_base_tip=est.T_base_tip,
            status=int(fo.status),
            contact_force=np.asarray(fo.force, dtype=float),
            contact_s=est.contact_s if fo.contact else None,
            fresh=False,
            stage="contact",
            force_only=True,
        )

    @staticmethod
    def _estimate(time, t, ce) -> Estimate:
        """The :class:`Estimate` of one contact estimator result (made at ``time``)."""
        if isinstance(ce, Exception):
            return Estimate(time, False, f"contact estimator raised {type(ce).__name__}: {ce}", t,
                            stage="contact")  # fmt: skip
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
            stage="contact",
        )
