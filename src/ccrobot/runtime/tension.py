"""Gauge counts -> cable tensions, with the tare over the first rest window.

:class:`TensionStage` steps the ``ccrobot.sensing`` calibration one sample at a time
(:class:`ccrobot.sensing.TensionEstimator`) and tares it once over the first rest window
(samples with ``known_state``, or the first ``tare_duration`` of the calibration). Until the
tare is done (:attr:`TensionStage.tared`), the run is in its taring phase
(:class:`ccrobot.runtime.lifecycle.Phase`) and the estimate stage marks its estimates
untared.
"""

from __future__ import annotations

import threading

import numpy as np

from ccrobot.sensing import (
    Calibration,
    TensionEstimator,
    features_from_volts,
    flags_from_counts,
    offset_from_known_state,
    voltage_from_counts,
)

__all__ = ["TARE_STRIDE", "TensionStage"]

#: The tare solves for the offsets on every TARE_STRIDE-th rest sample.
TARE_STRIDE = 10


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

    def recorded(self, tension) -> np.ndarray:
        """Tensions a recording already holds (8,) [N] (a noise-free twin session: no gauge
        counts): calibrated and tared by whoever recorded them, so the tare is done."""
        self.tared = True
        return np.asarray(tension, dtype=float)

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
