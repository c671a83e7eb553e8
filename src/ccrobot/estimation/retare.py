"""The F/T's lateral force bias and the contact wrench's moments re-tared on frames without
a contact.

The F/T bias drifts after its tare (the Nano17: a rate of about 0.2 mN/s per axis, so
12 mN a minute after the tare), and the estimator's force noise grows with it
(:meth:`ccrobot.estimation.NoiseModel.wrench_covariance`): late in a session a light contact
hides under the drift. On the base's lateral axes (x, y) the step-1 force of a frame without
a contact is the F/T's bias and noise alone (the cables pull along the base axis), so those
frames measure the drifted bias: :class:`LateralRetare` averages the last ``window`` of them
and the estimator takes that mean off the lateral force, its noise then being the mean's
(white noise / sqrt(n)) plus the drift since the mean's time.

The axial force (:class:`AxialRetare`): on the base axis the step-1 force of a frame
without a contact is the F/T's axial bias and the sum of the eight tension errors. With the
gauges read through a hysteresis-aware calibration that sum is a slow bias (up to 30 mN on
the bench's probes, steady through a press: within a few millinewtons of the no-contact
frames' around it), not a per-frame error, so the no-contact frames measure it as they do
the moments': the mean of the last ``window`` of them is taken off, and the axial force's
tension part of the covariance becomes the errors' change since those frames (the error
model about their mean tension and time), its F/T part the mean's white noise and the drift
since. The no-contact frames' re-tared axial force against that variance is what
:class:`~ccrobot.estimation.axial_level.AxialLevel` measures.

The moments (:class:`MomentRetare`): on a frame without a contact the step-1 moments are the
F/T's moment bias and the cables' moment of the tension errors, W_M e. Those errors are slow
(hysteresis: a pulled cable reads high and its bracket partner low for seconds), so they
move the moments by a bias that follows the stroke, not by white noise, and the tare's noise
model, which treats them as independent per frame, is short on the moments between contacts
and biases a press's location by bias / |F|. The mean of the last ``window`` no-contact
frames' moments is taken off, and the tension part of the moments' covariance is then the
errors' change since those frames: the tension error model
(:meth:`~ccrobot.estimation.NoiseModel.tension_covariance`) about their mean tension and
their mean time instead of the tare's rest and time (the F/T's moment drift likewise).
The re-tared moments of each no-contact frame, against that covariance before the frame
joins the mean, measure the noise level of the re-tared moments over the last
``scale_window`` such frames, its F/T's and its cables' parts each by its own scale
(:class:`~ccrobot.estimation.moment_noise.MomentNoiseLevel`; ``scale``, the mean chi^2 per
component clipped to 0.25-4, is kept for diagnostics): the moments' contact test (a constant
false-alarm rate: the null measured on the frames without a contact) and the location and
force use it (:meth:`MomentRetare.measured`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ccrobot.estimation.moment_noise import MomentNoiseLevel

__all__ = ["AxialRetare", "LateralRetare", "MomentRetare"]


class LateralRetare:
    """Running mean of the lateral step-1 force over the last ``window`` no-contact frames.

    ``add(time, force_xy)`` takes one frame called no contact (base frame, [s], [N]);
    ``bias`` (2,) [N] is the mean once ``min_frames`` are in (zero before), ``time`` [s]
    the frames' mean time (None before), ``n`` the frames in it."""

    def __init__(self, window: int = 32, min_frames: int = 8) -> None:
        self.window, self.min_frames = int(window), int(min_frames)
        self.reset()

    def reset(self) -> None:
        self._t: deque = deque(maxlen=self.window)
        self._f: deque = deque(maxlen=self.window)
        self.bias = np.zeros(2)
        self.time: float | None = None
        self.n = 0

    def add(self, time: float, force_xy) -> None:
        self._t.append(float(time))
        self._f.append(np.asarray(force_xy, dtype=float)[:2].copy())
        if len(self._t) >= self.min_frames:
            self.bias = np.mean(self._f, axis=0)
            self.time = float(np.mean(self._t))
            self.n = len(self._t)

    def lateral_variance(
        self, time: float, white: float, drift_rate: float, tared_at: float
    ) -> tuple[float, float]:
        """(variance of the re-tared lateral force, variance of the tare's) at ``time`` [N^2]
        for the F/T's ``white`` noise per sample [N] and bias drift rate [N/s], the tare
        made at ``tared_at`` [s]."""
        tare = (drift_rate * max(time - tared_at, 0.0)) ** 2
        if self.time is None:
            return tare, tare
        return white**2 / self.n + (drift_rate * max(time - self.time, 0.0)) ** 2, tare


class _NoContactWindow:
    """The last ``window`` frames called no contact: their times, values (the re-tared
    quantity, a number or an array) and tensions (8,) [N]; ``bias``, ``tension`` and
    ``time`` their means once ``min_frames`` are in (``bias`` zero, the others None
    before), ``n`` the frames in them. :class:`MomentRetare` and :class:`AxialRetare` keep
    one each (the same frames), and both take the tension errors' change since those frames
    from :meth:`tension_change`."""

    def __init__(self, window: int, min_frames: int, zero) -> None:
        self.window, self.min_frames = int(window), int(min_frames)
        self._zero = zero
        self.reset()

    def reset(self) -> None:
        self._t: deque = deque(maxlen=self.window)
        self._v: deque = deque(maxlen=self.window)
        self._T: deque = deque(maxlen=self.window)
        self.bias = self._zero()
        self.tension: np.ndarray | None = None
        self.time: float | None = None
        self.n = 0

    def _append(self, time: float, value, tension) -> None:
        self._t.append(float(time))
        self._v.append(value)
        self._T.append(np.asarray(tension, dtype=float).copy())
        if len(self._t) >= self.min_frames:
            mean = np.mean(self._v, axis=0)
            self.bias = float(mean) if np.ndim(mean) == 0 else mean
            self.tension = np.mean(self._T, axis=0)
            self.time = float(np.mean(self._t))
            self.n = len(self._t)

    def tension_change(self, noise, time: float, tension) -> tuple[float, np.ndarray]:
        """(dt [s], C_r (8, 8) [N^2]): the time since the frames' mean time and the tension
        errors' change since them, the error model about their mean tension ``dt`` after
        them (:meth:`~ccrobot.estimation.NoiseModel.tension_covariance`), at the frame's
        ``time`` and ``tension`` (8,). Computed once per frame for both re-tares: the
        moments' and the axial force's windows hold the same frames, so the second asks
        for what the first computed (the last answer kept, matched on its inputs)."""
        dt = max(time - self.time, 0.0)
        key = (dt, np.asarray(tension, dtype=float).tobytes(), self.tension.tobytes())
        last = _LAST[0]
        if last is None or last[0] is not noise or last[1] != key:
            last = (noise, key, noise.tension_covariance(tension, self.tension, None, dt))
            _LAST[0] = last  # (one assignment: a reader sees the old entry or the new)
        return dt, last[2]

    def ft_change(self, white: float, drift: float, time: float, dt: float, tared_at: float):
        """The F/T part's change of a re-tared variance [N^2 or N^2 m^2]: the mean's white
        noise (``white`` per input) and the drift (``drift`` per s) ``dt`` after the
        frames' mean time in place of the drift since the tare at ``tared_at`` [s]."""
        return white**2 / self.n + (drift * dt) ** 2 - (drift * max(time - tared_at, 0.0)) ** 2


# (noise model, inputs, C_r) of the last tension_change; C_r is shared, never written to
_LAST: list = [None]


class MomentRetare(_NoContactWindow):
    """Running mean of the step-1 moments over the last ``window`` no-contact frames.

    ``add(time, moment, tension)`` takes one frame called no contact: its step-1 moments
    (3,) [N m, base frame, about the base origin] and its tensions (8,) [N]; ``bias`` (3,)
    [N m] is their mean once ``min_frames`` are in (zero before), ``tension`` (8,) [N] the
    frames' mean tension and ``time`` [s] their mean time (None before), ``n`` the frames."""

    def __init__(
        self, window: int = 32, min_frames: int = 8, scale_window: int = 64, scale_min: int = 16
    ) -> None:
        self.scale_window, self.scale_min = int(scale_window), int(scale_min)
        super().__init__(window, min_frames, lambda: np.zeros(3))

    def reset(self) -> None:
        super().reset()
        # the re-tared moments' noise by its F/T and cables' parts (moment_noise)
        self.level = MomentNoiseLevel(self.scale_window, self.scale_min)
        self.chi2: float | None = None  # the running frame's (set by retared)

    @property
    def scale(self) -> float:
        """The re-tared moments' mean chi^2 per component on the no-contact frames, clipped
        to 0.25-4 (1 before ``scale_min`` of them; diagnostics: :meth:`measured` takes the
        F/T's and the cables' parts apart, ``level.scales``)."""
        return self.level.common

    def add(self, time: float, moment, tension) -> None:
        self.level.add()  # this frame's re-tared moments against their model, if any
        self._append(time, np.asarray(moment, dtype=float)[:3].copy(), tension)

    def retared(self, wc, cov, time: float, tension, tension_cov, noise, W, tared_at: float):
        """(wc, cov) with the moments re-tared: ``wc`` (6,) the step-1 contact wrench,
        ``cov`` (6, 6) its covariance whose tension part is W ``tension_cov`` W' (the tension
        errors since the tare, at the frame's ``tension`` (8,)), ``noise`` the
        :class:`~ccrobot.estimation.NoiseModel`, ``W`` (6, 8) the cables' unit wrenches,
        ``tared_at`` [s] the tare's time. The moments lose ``bias``; their tension part
        becomes the errors' change since the frames' mean (the error model about their mean
        tension, ``time - self.time`` after them), also in its correlation with the force;
        their F/T part the mean's white noise and the drift since. New arrays; unchanged
        before ``min_frames`` no-contact frames."""
        self.chi2 = None
        self.level.skip()
        if self.time is None:
            return wc, cov
        dt, C_r = self.tension_change(noise, time, tension)
        WM = W[3:]
        d_mm = WM @ (C_r - tension_cov) @ WM.T
        d_fm = W[:3] @ (C_r - tension_cov) @ WM.T
        ft = self.ft_change(noise.ft_white()[1], noise.ft_drift_torque, time, dt, tared_at)
        out = cov.copy()
        out[3:, 3:] += d_mm + ft * np.eye(3)
        out[:3, 3:] += d_fm
        out[3:, :3] += d_fm.T
        w = wc.copy()
        w[3:] -= self.bias
        self.chi2 = self.level.observe(w[3:], out[3:, 3:], WM @ C_r @ WM.T)
        return w, out

    def measured(self, cov: np.ndarray, contact: bool = False) -> np.ndarray:
        """``cov`` (6, 6) with the re-tared moments' noise as the no-contact frames
        themselves show it, by its two parts (:class:`~ccrobot.estimation.moment_noise.
        MomentNoiseLevel`): the F/T's and the cables' (the tension errors' change since the
        re-tare's frames, across the robot) each scaled by its own measured factor, the
        force-moment block mapped with the moments, the force block untouched. The moments'
        contact test (:mod:`ccrobot.estimation.calling`) and the location and force take it:
        the error model keeps each cable's per-sample floor after a re-tare although the mean
        takes the floor's slow part off (the bench's drive unit 1: 13 mN per cable, 8 mN of it
        white), so the model's cables' part is too wide (docs/perception.md, "The friction's
        lever and the measured moments"), while the F/T's is its specification. The model's
        own ``cov`` before ``scale_min`` frames. ``contact``: for a frame with a contact (the
        location and force), the cables' part with its margin (``MomentNoiseLevel.
        contact_scales``)."""
        return self.level.measured(cov, contact)


class AxialRetare(_NoContactWindow):
    """Running mean of the axial step-1 force over the last ``window`` no-contact frames.

    ``add(time, force_axial, tension)`` takes one frame called no contact: its step-1
    force along the base axis [N] and its tensions (8,) [N]; ``bias`` [N] is their mean
    once ``min_frames`` are in (0 before), ``tension`` (8,) [N] the frames' mean tension,
    ``time`` [s] their mean time (None before), ``n`` the frames. The defaults are
    :class:`MomentRetare`'s: both re-tare the cables' wrench on the same frames, so the
    covariance of the axial force with the moments is the same errors' change since them."""

    def __init__(self, window: int = 32, min_frames: int = 8) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"AxialRetare.window = {window!r}: must be an integer >= 1")
        if (
            isinstance(min_frames, bool)
            or not isinstance(min_frames, int)
            or not 1 <= min_frames <= window
        ):
            raise ValueError(
                f"AxialRetare.min_frames = {min_frames!r}: must be an integer in [1, window]"
            )
        super().__init__(window, min_frames, float)

    def add(self, time: float, force_axial: float, tension) -> None:
        if np.isfinite(force_axial):
            self._append(time, float(force_axial), tension)

    def retared(self, wc, cov, time: float, tension, tension_cov, noise, W, tared_at: float):
        """(wc, cov) with the axial force re-tared: ``wc`` (6,) the step-1 contact wrench
        (base frame, force then moment), ``cov`` (6, 6) its covariance whose axial tension
        part is W_z ``tension_cov`` W_z' (the errors since the tare at the frame's
        ``tension`` (8,) [N]); ``noise`` the :class:`~ccrobot.estimation.NoiseModel`, ``W``
        (6, 8) the cables' unit wrenches, ``tared_at`` [s] the tare's time. The axial force
        loses ``bias``; its variance's tension part becomes W_z C_r W_z' with C_r the error
        model about the frames' mean tension, ``time - self.time`` after them, and its F/T
        part the mean's white noise and the drift since (the covariance with the moments is
        :meth:`MomentRetare.retared`'s). New arrays; unchanged before ``min_frames``
        no-contact frames."""
        if self.time is None:
            return wc, cov
        dt, C_r = self.tension_change(noise, time, tension)
        wz = W[2]
        ft = self.ft_change(noise.ft_white()[0], noise.ft_drift_force, time, dt, tared_at)
        out = cov.copy()
        out[2, 2] += float(wz @ (C_r - tension_cov) @ wz) + ft
        w = wc.copy()
        w[2] -= self.bias
        return w, out
