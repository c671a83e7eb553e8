"""Fast evaluation of a calibration: a batch path (numba features + numpy layers) and a
compiled single-sample path for the real-time loop, behind one set of conventions.

Tensions come out in ascending cable order (C1..C8), N. A bracket whose gauge sample is
flagged (NaN, saturated, a fault status bit, stale) gives NaN for both of its cables, and the
flag is reported per cable: never a silently wrong tension.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ccrobot.sensing.calibration import Calibration
from ccrobot.sensing.el3164 import (
    COUNTS_FULL_SCALE,
    FLAG_ERROR,
    FLAG_INVALID_PDO,
    FLAG_NAN,
    FLAG_OVERRANGE,
    FLAG_SATURATED,
    FLAG_STALE,
    FLAG_UNDERRANGE,
    STATUS_ERROR,
    STATUS_OVERRANGE,
    STATUS_TXPDO_STATE,
    STATUS_TXPDO_TOGGLE,
    STATUS_UNDERRANGE,
    VOLTS_FULL_SCALE,
    flags_from_counts,
    voltage_from_counts,
)
from ccrobot.sensing.features import features_from_volts, features_kernel, initial_feature_state
from ccrobot.sensing.network import evaluate_network, network_kernel, pack_network


@dataclass(frozen=True, eq=False)
class TensionEstimate:
    """Cable tensions over a recording.

    Parameters
    ----------
    tension : ndarray, shape (n_samples, n_channels)
        Cable tension, N, ascending cable order; NaN where ``flags`` is not 0.
    flags : ndarray of uint8, shape (n_samples, n_channels)
        Per cable, the OR of the quality flags of its bracket's two gauges.
    offset : ndarray, shape (n_samples, n_channels)
        Zero offset subtracted from each gauge, V.
    """

    tension: NDArray[np.float64]
    flags: NDArray[np.uint8]
    offset: NDArray[np.float64]


def cable_flags_from_gauge_flags(cal: Calibration, gauge_flags: NDArray) -> NDArray[np.uint8]:
    """Per-cable flags: each cable gets the OR of its bracket's two gauge flags."""
    out = np.zeros_like(gauge_flags, dtype=np.uint8)
    for (g1, g2), (ia, ib) in zip(
        cal.layout.bracket_gauges, cal.layout.bracket_tension_index, strict=True
    ):
        both = gauge_flags[..., g1] | gauge_flags[..., g2]
        out[..., ia] = both
        out[..., ib] = both
    return out


def tensions_from_features(cal: Calibration, features: NDArray) -> NDArray[np.float64]:
    """Cable tensions in ascending cable order from per-bracket features.

    Parameters
    ----------
    cal : Calibration
    features : ndarray, shape (..., n_brackets, n_features)

    Returns
    -------
    tension : ndarray, shape (..., n_channels), N
    """
    pairs = evaluate_network(cal.network, features)
    out = np.empty(pairs.shape[:-2] + (cal.n_channels,))
    for b, (ia, ib) in enumerate(cal.layout.bracket_tension_index):
        out[..., ia] = pairs[..., b, 0]
        out[..., ib] = pairs[..., b, 1]
    return out


def _check_counts(cal: Calibration, counts: NDArray) -> None:
    if counts.ndim != 2 or counts.shape[1] != cal.n_channels:
        raise ValueError(
            f"counts must have shape (n_samples, {cal.n_channels}) for this calibration "
            f"({cal.n_channels} gauge channels), got {counts.shape}"
        )


def _first_nonfinite(a: NDArray) -> str:
    """'; first non-finite at index i: v (k of n)', never the whole array."""
    bad = np.flatnonzero(~np.isfinite(a.ravel()))
    if bad.size == 0:
        return ""
    return f"; first non-finite at flat index {bad[0]}: {float(a.ravel()[bad[0]])!r} ({bad.size} of {a.size})"


def estimate_tensions(
    cal: Calibration,
    counts: ArrayLike,
    time: ArrayLike,
    *,
    status: ArrayLike | None = None,
    offset: ArrayLike | None = None,
) -> TensionEstimate:
    """Cable tensions for a whole recording (batch path).

    Parameters
    ----------
    cal : Calibration
    counts : array_like, shape (n_samples, n_channels)
        EL3164 process values (NaN where missing).
    time : array_like, shape (n_samples,)
        Sample times, s, strictly increasing.
    status : array_like, shape (n_samples, n_channels), optional
        EL3164 status words.
    offset : array_like, shape (n_channels,) or (n_samples, n_channels), optional
        Gauge zero offsets, V (from :mod:`ccrobot.sensing.drift`); zero when omitted.

    Returns
    -------
    TensionEstimate
    """
    c = np.asarray(counts, dtype=float)
    _check_counts(cal, c)
    t = np.asarray(time, dtype=float)
    if t.shape != (c.shape[0],):
        raise ValueError(f"time must have shape ({c.shape[0]},), got {t.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise ValueError("time must be strictly increasing")
    gauge_flags = flags_from_counts(c, status)
    valid = gauge_flags == 0
    off = np.zeros(cal.n_channels) if offset is None else np.asarray(offset, dtype=float)
    off = np.broadcast_to(off, c.shape)
    feats = features_from_volts(cal.features, voltage_from_counts(c), t, off, valid)
    tension = tensions_from_features(cal, feats)
    flags = cable_flags_from_gauge_flags(cal, gauge_flags)
    tension[flags != 0] = np.nan
    return TensionEstimate(tension=tension, flags=flags, offset=np.array(off))


class _StepNetwork(NamedTuple):
    """The packed network of :func:`~ccrobot.sensing.network.network_kernel` and its scratch
    (see :class:`~ccrobot.sensing.network.PackedNetwork`), one argument of the step kernel."""

    input_mean: NDArray[np.float64]
    input_scale: NDArray[np.float64]
    powers: NDArray[np.int64]
    identity_expansion: bool
    flat: NDArray[np.float64]
    sizes: NDArray[np.int64]
    activation_code: int
    output_mean: NDArray[np.float64]
    output_scale: NDArray[np.float64]
    buf: NDArray[np.float64]  # (2, max_width) scratch


class _StepLayout(NamedTuple):
    """Feature parameters and cable order of the step kernel (constant per calibration)."""

    widths: NDArray[np.float64]  # play-operator widths, V
    taus: NDArray[np.float64]  # creep time constants, s
    closures: NDArray[np.float64]  # Dahl closures, V
    deadband: float  # Dahl input deadband, V
    tau_pre: float  # prefilter time constant, s
    cable_index: NDArray[np.int64]  # (n_brackets, 2): cable of each bracket output


class _StepState(NamedTuple):
    """Per-channel state the step kernel updates in place."""

    toggle: NDArray[np.int64]  # (n_channels, 2): last TxPDO toggle bit (-1: none), toggling seen
    features: NDArray[np.float64]  # feature state of initial_feature_state
    feat: NDArray[np.float64]  # (1, n_brackets, n_features) feature scratch
    flags: NDArray[np.uint8]  # (n_channels,): gauge flags of the last sample


@njit(cache=True)
def _step_kernel(
    counts, status, has_status, t, offset, layout, net, st, tension
):  # pragma: no cover
    # One sample: validity flags, feature update (the batch kernel on a 1-sample view),
    # network, and scatter into cable order. layout, net, st: plain tuples in the field order
    # of _StepLayout, _StepNetwork, _StepState (st and tension are written in place). Plain,
    # not named: numba types a NamedTuple argument on its slow Python path, ~1 us per call
    # each (measured), while a plain tuple costs what separate arguments cost.
    widths, taus, closures, deadband, tau_pre, cable_index = layout
    toggle_prev, features_state, feat, gauge_flags = st
    (
        input_mean,
        input_scale,
        powers,
        identity_expansion,
        flat,
        sizes,
        activation_code,
        output_mean,
        output_scale,
        buf,
    ) = net
    n_ch = counts.size
    volts = np.empty((1, n_ch))
    valid = np.empty((1, n_ch), dtype=np.bool_)
    for c in range(n_ch):
        f = 0
        x = counts[c]
        if np.isnan(x):
            f |= FLAG_NAN
        elif x >= COUNTS_FULL_SCALE or x < 0:
            f |= FLAG_SATURATED
        if has_status:
            s = status[c]
            if s & STATUS_UNDERRANGE:
                f |= FLAG_UNDERRANGE
            if s & STATUS_OVERRANGE:
                f |= FLAG_OVERRANGE
            if s & STATUS_ERROR:
                f |= FLAG_ERROR
            if s & STATUS_TXPDO_STATE:
                f |= FLAG_INVALID_PDO
            tog = 1 if s & STATUS_TXPDO_TOGGLE else 0
            if toggle_prev[c, 0] >= 0:
                if tog != toggle_prev[c, 0]:
                    toggle_prev[c, 1] = 1  # toggling seen on this channel
                elif toggle_prev[c, 1] == 1:
                    f |= FLAG_STALE
            toggle_prev[c, 0] = tog
        gauge_flags[c] = f
        volts[0, c] = x * (VOLTS_FULL_SCALE / COUNTS_FULL_SCALE)
        valid[0, c] = f == 0
    times = np.empty(1)
    times[0] = t
    features_kernel(
        volts,
        times,
        offset.reshape(1, n_ch),
        valid,
        widths,
        taus,
        closures,
        deadband,
        tau_pre,
        features_state,
        feat,
    )
    pair = np.empty((feat.shape[1], 2))
    network_kernel(
        feat[0],
        input_mean,
        input_scale,
        powers,
        identity_expansion,
        flat,
        sizes,
        activation_code,
        output_mean,
        output_scale,
        buf,
        pair,
    )
    for b in range(pair.shape[0]):
        bad = gauge_flags[2 * b] | gauge_flags[2 * b + 1]
        for j in range(2):
            tension[cable_index[b, j]] = np.nan if bad else pair[b, j]


class TensionEstimator:
    """Streaming tension estimation, one sample at a time (compiled path).

    Parameters
    ----------
    cal : Calibration
    offset : array_like, shape (n_channels,), optional
        Initial gauge zero offsets, V (set later with :meth:`set_offset`, e.g. after a tare).

    Notes
    -----
    Gives the same tensions as :func:`estimate_tensions` on the same samples (tested). The
    estimator owns its feature state; :meth:`reset` starts a new recording.

    Examples
    --------
    ``est = TensionEstimator(cal); tension_N = est.step(counts_row, time_s)``
    """

    def __init__(self, cal: Calibration, offset: ArrayLike | None = None) -> None:
        self.calibration = cal
        p = pack_network(cal.network)
        # the kernel's structured arguments, as plain tuples (see _step_kernel)
        self._net = tuple(
            _StepNetwork(
                p.input_mean,
                p.input_scale,
                p.powers,
                p.identity_expansion,
                p.flat,
                p.sizes,
                p.activation_code,
                p.output_mean,
                p.output_scale,
                np.zeros((2, p.max_width)),
            )
        )
        self._layout = tuple(
            _StepLayout(
                np.asarray(cal.features.play_widths, dtype=float),
                np.asarray(cal.features.creep_time_constants, dtype=float),
                np.asarray(cal.features.dahl_closures, dtype=float),
                float(cal.features.dahl_deadband),
                1.0 / (2.0 * np.pi * cal.features.prefilter_cutoff),
                np.asarray(cal.layout.bracket_tension_index, dtype=np.int64),
            )
        )
        self._feat = np.zeros((1, cal.layout.n_brackets, cal.features.n_features))
        self._no_status = np.zeros(cal.n_channels, dtype=np.int64)
        self.offset = np.zeros(cal.n_channels)
        self.reset()
        if offset is not None:
            self.set_offset(offset)

    def reset(self) -> None:
        """Forget the feature state (start of a new recording); keeps the offset."""
        self._state = initial_feature_state(self.calibration.features, self.calibration.n_channels)
        self._toggle = np.full((self.calibration.n_channels, 2), -1, dtype=np.int64)
        self._toggle[:, 1] = 0
        self.flags = np.zeros(self.calibration.n_channels, dtype=np.uint8)
        self._last_time = -np.inf
        self._step_state = tuple(_StepState(self._toggle, self._state, self._feat, self.flags))

    def set_offset(self, offset: ArrayLike) -> None:
        """Set the gauge zero offsets, V, shape (n_channels,)."""
        off = np.array(offset, dtype=float)
        if off.shape != (self.calibration.n_channels,) or not np.all(np.isfinite(off)):
            raise ValueError(
                f"offset must be {self.calibration.n_channels} finite values in V, got shape "
                f"{off.shape}" + _first_nonfinite(off)
            )
        self.offset = off

    def step(
        self, counts: ArrayLike, time: float, status: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Tensions for one sample.

        Parameters
        ----------
        counts : array_like, shape (n_channels,)
            EL3164 process values of this sample.
        time : float
            Sample time, s, later than the previous sample's.
        status : array_like, shape (n_channels,), optional
            EL3164 status words.

        Returns
        -------
        tension : ndarray, shape (n_channels,)
            N, ascending cable order; NaN for cables whose bracket sample is flagged (the
            per-gauge flags are in ``self.flags``).
        """
        c = np.asarray(counts, dtype=np.float64)
        if not c.flags.writeable:  # (a read-only array is another type: a second compile)
            c = c.copy()
        if c.shape != (self.calibration.n_channels,):
            raise ValueError(
                f"counts must have shape ({self.calibration.n_channels},) for this "
                f"calibration, got {c.shape}"
            )
        if not time > self._last_time:
            raise ValueError(f"time must increase: {time!r} s after {self._last_time!r} s")
        self._last_time = time
        has_status = status is not None
        s = np.asarray(status, dtype=np.int64) if has_status else self._no_status
        if not s.flags.writeable:
            s = s.copy()
        out = np.empty(self.calibration.n_channels)
        _step_kernel(
            c,
            s,
            has_status,
            float(time),
            self.offset,
            self._layout,
            self._net,
            self._step_state,
            out,
        )
        return out
