"""Zero-point drift: a tare at the start of a run and online tracking of the gauge zeros.

The paper's brackets drift between trials enough to force a recalibration before each run
(Sec. IV). The calibration maps *zeroed* gauge voltages ``v - d`` to tensions, so drift is a
change of the offsets ``d`` (V, one per gauge), which are estimated here without refitting:

* **Known state.** Whenever the system rests in a state whose cable tensions are known (the
  straight robot with its pretension; on the calibration rig the capstan at home), each
  bracket's two offsets follow from two equations: find ``d`` such that the calibration,
  fed the current features with ``x = v - d``, returns the known tensions (Newton's method
  on the 2x2 system, per sample, averaged over a block of samples).
* **Tare** (:func:`tare_offset`): one such estimate over the rest window at the start of a
  run, held for the whole run. Removes the session-to-session zero offset.
* **Online tracking** (:class:`ZeroTracker`): every later rest period gives a new
  measurement; a per-gauge Kalman filter with a constant-rate model (offset and its drift
  rate, both random walks) fuses them and extrapolates between them, causally. Removes the
  slow drift within a run (warming motor, creep of the adhesive) as well.

With no known-state column in a recording, the first ``tare_duration`` seconds are taken as
the rest window (the run must start at rest) and tracking reduces to the tare.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ccrobot.sensing.calibration import Calibration
from ccrobot.sensing.el3164 import flags_from_counts, voltage_from_counts
from ccrobot.sensing.features import features_from_volts
from ccrobot.sensing.inference import TensionEstimate, estimate_tensions, tensions_from_features
from ccrobot.sensing.sessions import Session

DRIFT_MODES = ("none", "tare", "track")


@dataclass(frozen=True)
class ZeroTrackingParams:
    """Settings of the online zero tracker (SI units).

    Parameters
    ----------
    block_duration : float
        Rest samples are grouped into blocks of this length, one measurement each, s.
    min_block_fraction : float
        A block shorter than this fraction of ``block_duration`` (the tail of a rest
        period) is dropped.
    measurement_noise : float
        Standard deviation of one block's offset measurement, V (hysteresis and creep
        residuals at rest dominate it, not the white noise).
    offset_walk : float
        Random-walk intensity of the offset itself, V/sqrt(s).
    rate_walk : float
        Random-walk intensity of the drift rate, V/s/sqrt(s).
    initial_rate_std : float
        Prior standard deviation of the drift rate at the tare, V/s.
    """

    block_duration: float = 0.2
    min_block_fraction: float = 0.5
    measurement_noise: float = 0.02
    offset_walk: float = 1.0e-3
    rate_walk: float = 2.0e-4
    initial_rate_std: float = 5.0e-3

    def __post_init__(self) -> None:
        for name in ("block_duration", "measurement_noise"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"ZeroTrackingParams.{name} must be > 0, got {v!r}")
        for name in ("offset_walk", "rate_walk", "initial_rate_std"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"ZeroTrackingParams.{name} must be >= 0, got {v!r}")
        if not 0.0 <= self.min_block_fraction <= 1.0:
            raise ValueError(
                f"ZeroTrackingParams.min_block_fraction must be in [0, 1], got "
                f"{self.min_block_fraction!r}"
            )


@dataclass(frozen=True)
class OffsetMeasurement:
    """Gauge offsets from one known-state block.

    Parameters
    ----------
    time : float
        Time of the block's last sample, s (the measurement is usable from then on).
    offset : ndarray, shape (n_channels,)
        Gauge zero offsets, V.
    residual : float
        Largest tension residual of the Newton solve, N.
    n_samples : int
        Samples in the block.
    """

    time: float
    offset: NDArray[np.float64]
    residual: float
    n_samples: int


def offset_from_known_state(
    cal: Calibration,
    features: NDArray,
    tension_known: ArrayLike | None = None,
    *,
    max_iter: int = 8,
    step: float = 1.0e-4,
) -> tuple[NDArray[np.float64], float]:
    """Gauge offsets that make the calibration return the known tensions.

    Parameters
    ----------
    cal : Calibration
    features : ndarray, shape (n_samples, n_brackets, n_features)
        Features computed with zero offset (``x = v``) over samples at the known state.
    tension_known : array_like, shape (n_channels,), optional
        Cable tensions at the known state, N; the calibration's ``known_state_tension``
        when omitted.
    max_iter : int
        Newton iterations.
    step : float
        Finite-difference step for the Jacobian, V.

    Returns
    -------
    offset : ndarray, shape (n_channels,)
        Mean over the samples of the per-sample solutions, V.
    residual : float
        Largest remaining tension error of any sample, N.
    """
    f0 = np.asarray(features, dtype=float)
    if f0.ndim != 3 or f0.shape[0] == 0:
        raise ValueError(f"features must have shape (n>0, n_brackets, n_features), got {f0.shape}")
    target = cal.known_state_tension if tension_known is None else np.asarray(tension_known, float)
    if target.shape != (cal.n_channels,):
        raise ValueError(
            f"tension_known must have shape ({cal.n_channels},) (N), got shape {target.shape}"
        )
    bad = np.flatnonzero(~np.isfinite(target) | (target < 0) | (target > 1000.0))
    if bad.size:
        raise ValueError(
            f"tension_known[{bad[0]}] = {float(target[bad[0]])!r}: must be finite, in [0, 1000] N "
            f"({bad.size} of {target.size} values)"
        )
    layout = cal.layout
    idx = np.asarray(layout.bracket_tension_index)  # (n_b, 2)
    gauges = np.asarray(layout.bracket_gauges)  # (n_b, 2)
    want = target[idx]  # (n_b, 2)
    n = f0.shape[0]
    d = np.zeros((n, layout.n_brackets, 2))

    def pairs(dd: NDArray) -> NDArray:
        f = f0.copy()
        f[:, :, 0:2] -= dd
        t = tensions_from_features(cal, f)  # (n, n_ch)
        return t[:, idx]  # (n, n_b, 2)

    resid = np.inf
    for _ in range(max_iter):
        r = pairs(d) - want  # (n, n_b, 2)
        resid = float(np.max(np.abs(r)))
        if resid < 1e-9:
            break
        jac = np.empty((n, layout.n_brackets, 2, 2))
        for j in range(2):
            dd = d.copy()
            dd[:, :, j] += step
            jac[..., j] = (pairs(dd) - (r + want)) / step
        d = d - np.linalg.solve(jac, r[..., None])[..., 0]
    resid = float(np.max(np.abs(pairs(d) - want)))
    offset = np.zeros(cal.n_channels)
    mean_d = d.mean(axis=0)
    for b in range(layout.n_brackets):
        offset[gauges[b]] = mean_d[b]
    return offset, resid


def known_state_blocks(
    time: NDArray, known: NDArray, block_duration: float, min_fraction: float
) -> list[NDArray[np.intp]]:
    """Sample indices of the known-state blocks: each rest run cut into pieces in time order."""
    known = np.asarray(known, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], known.astype(np.int8), [0]])))
    dt = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    blocks = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        k = np.floor((time[start:stop] - time[start]) / block_duration + 1e-9).astype(np.intp)
        for j in range(int(k.max()) + 1):
            sel = np.flatnonzero(k == j) + start
            if sel.size and time[sel[-1]] - time[sel[0]] + dt >= min_fraction * block_duration:
                blocks.append(sel)
    return blocks


def tare_window(session: Session, tare_duration: float) -> NDArray[np.bool_]:
    """Rest window at the start of a session: its first known-state run, else the first
    ``tare_duration`` seconds. Shape (n_samples,)."""
    t = session.time
    first = t - t[0] < tare_duration
    if session.known_state is None or not session.known_state[0]:
        return first
    stop = np.flatnonzero(~session.known_state)
    end = stop[0] if stop.size else t.size
    mask = np.zeros(t.size, dtype=bool)
    mask[:end] = True
    return mask & first


@dataclass
class ZeroTracker:
    """Causal per-gauge Kalman filter on (offset, drift rate), fed by offset measurements.

    Parameters
    ----------
    params : ZeroTrackingParams
    n_channels : int

    Notes
    -----
    State per gauge ``[d, r]`` (V, V/s); ``d(t + dt) = d + r dt``; process noise from the
    random walks of ``d`` and ``r``; measurement ``d`` with ``measurement_noise``. The first
    measurement (the tare) initialises ``d``. The tracker is a small mutable object by design
    (it is the filter's state); it never writes into arrays it was given.
    """

    params: ZeroTrackingParams
    n_channels: int
    time: float = field(default=float("nan"), init=False)
    _x: NDArray = field(default=None, init=False, repr=False)
    _p: NDArray = field(default=None, init=False, repr=False)

    @property
    def initialised(self) -> bool:
        return self._x is not None

    def offset_at(self, time: float) -> NDArray[np.float64]:
        """Predicted offsets at ``time`` (s) from the measurements so far, V, (n_channels,)."""
        if self._x is None:
            raise ValueError("ZeroTracker has no measurement yet: tare first")
        dt = max(time - self.time, 0.0)
        return self._x[:, 0] + self._x[:, 1] * dt

    def offsets_at(self, times: ArrayLike) -> NDArray[np.float64]:
        """Predicted offsets at several times (s), V, shape (n_times, n_channels)."""
        t = np.asarray(times, dtype=float)
        if self._x is None:
            raise ValueError("ZeroTracker has no measurement yet: tare first")
        dt = np.clip(t - self.time, 0.0, None)[:, None]
        return self._x[None, :, 0] + self._x[None, :, 1] * dt

    def update(self, time: float, offset: ArrayLike) -> None:
        """Fuse one offset measurement (V, shape (n_channels,)) taken at ``time`` (s)."""
        z = np.asarray(offset, dtype=float)
        if z.shape != (self.n_channels,) or not np.all(np.isfinite(z)):
            bad = np.flatnonzero(~np.isfinite(z.ravel()))
            first = f"; first non-finite at index {bad[0]}" if bad.size else ""
            raise ValueError(
                f"offset must be {self.n_channels} finite values in V, got shape {z.shape}{first}"
            )
        p = self.params
        r = p.measurement_noise**2
        if self._x is None:
            self._x = np.column_stack([z, np.zeros(self.n_channels)])
            self._p = np.zeros((self.n_channels, 2, 2))
            self._p[:, 0, 0] = r
            self._p[:, 1, 1] = p.initial_rate_std**2
            self.time = float(time)
            return
        dt = float(time) - self.time
        if dt < 0:
            raise ValueError(f"measurements must come in time order: {time} s after {self.time} s")
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = p.rate_walk**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        q[0, 0] += p.offset_walk**2 * dt
        x = self._x @ f.T
        cov = f @ self._p @ f.T + q
        s = cov[:, 0, 0] + r
        gain = cov[:, :, 0] / s[:, None]
        innov = z - x[:, 0]
        self._x = x + gain * innov[:, None]
        self._p = cov - gain[:, :, None] * cov[:, 0, None, :]
        self.time = float(time)


@dataclass(frozen=True, eq=False)
class DriftCorrectedEstimate:
    """Tensions of a session with drift handling.

    Parameters
    ----------
    estimate : TensionEstimate
        Tensions, flags and the offsets used, per sample.
    mode : str
        ``none``, ``tare`` or ``track``.
    measurements : tuple of OffsetMeasurement
        The known-state measurements used (the first is the tare).
    """

    estimate: TensionEstimate
    mode: str
    measurements: tuple[OffsetMeasurement, ...]


def offsets_for_session(
    cal: Calibration,
    session: Session,
    mode: str = "track",
    params: ZeroTrackingParams | None = None,
    tension_known: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], tuple[OffsetMeasurement, ...]]:
    """Per-sample gauge offsets of a session for a drift mode, causally.

    Parameters
    ----------
    cal : Calibration
    session : Session
        Its ``known_state`` column marks the rest periods (optional, see module notes).
    mode : {'none', 'tare', 'track'}
    params : ZeroTrackingParams, optional
    tension_known : array_like, shape (n_channels,), optional
        Tensions at the known state, N (default: the calibration's).

    Returns
    -------
    offset : ndarray, shape (n_samples, n_channels)
        V. In ``tare`` and ``track`` mode the tare window is zeroed with its own estimate;
        later samples only use measurements that end before them.
    measurements : tuple of OffsetMeasurement
    """
    if mode not in DRIFT_MODES:
        raise ValueError(f"drift mode must be one of {DRIFT_MODES}, got {mode!r}")
    if session.counts.shape[1] != cal.n_channels:
        raise ValueError(
            f"session {session.session_id!r} has {session.counts.shape[1]} gauge channels, "
            f"the calibration expects {cal.n_channels}"
        )
    params = ZeroTrackingParams() if params is None else params
    n = session.n_samples
    if mode == "none":
        return np.zeros((n, cal.n_channels)), ()
    gauge_flags = flags_from_counts(session.counts, session.status)
    valid = gauge_flags == 0
    feats = features_from_volts(
        cal.features, voltage_from_counts(session.counts), session.time, None, valid
    )
    usable = np.all(valid, axis=1)
    tare_mask = tare_window(session, cal.tare_duration) & usable
    if not tare_mask.any():
        raise ValueError(
            f"session {session.session_id!r}: no usable samples in the tare window (first "
            f"{cal.tare_duration} s at the known state)"
        )
    off0, res0 = offset_from_known_state(cal, feats[tare_mask], tension_known)
    t_tare = float(session.time[np.flatnonzero(tare_mask)[-1]])
    measurements = [OffsetMeasurement(t_tare, off0, res0, int(tare_mask.sum()))]
    if mode == "tare" or session.known_state is None:
        return np.broadcast_to(off0, (n, cal.n_channels)).copy(), tuple(measurements)
    later = session.known_state & usable & (session.time > t_tare)
    for sel in known_state_blocks(
        session.time, later, params.block_duration, params.min_block_fraction
    ):
        off, res = offset_from_known_state(cal, feats[sel], tension_known)
        measurements.append(
            OffsetMeasurement(float(session.time[sel[-1]]), off, res, int(sel.size))
        )
    tracker = ZeroTracker(params, cal.n_channels)
    offset = np.empty((n, cal.n_channels))
    times = session.time
    starts = np.searchsorted(times, [m.time for m in measurements], side="right")
    ends = np.append(starts[1:], n)
    offset[: starts[0]] = off0
    for m, a, b in zip(measurements, starts, ends, strict=True):
        tracker.update(m.time, m.offset)
        offset[a:b] = tracker.offsets_at(times[a:b])
    return offset, tuple(measurements)


#: Largest accepted ratio between a session's sample rate and its calibration's (either way).
MAX_RATE_RATIO = 2.0


def check_sample_rate(cal: Calibration, session: Session) -> None:
    """ValueError unless the session's median sample rate is within a factor
    :data:`MAX_RATE_RATIO` of the calibration's (the filters and time constants of the
    features assume it); a factor near 1000 means a time column in ms read as s, or back."""
    rate = session.sample_rate
    ratio = rate / cal.sample_rate
    if not (1.0 / MAX_RATE_RATIO <= ratio <= MAX_RATE_RATIO):
        hint = ""
        if 300 <= ratio <= 3000 or 300 <= 1 / ratio <= 3000:
            hint = " (a factor ~1000: is time_s in milliseconds?)"
        raise ValueError(
            f"session {session.session_id!r}: sample rate {rate:.6g} Hz differs from the "
            f"calibration's {cal.sample_rate:.6g} Hz by a factor {max(ratio, 1 / ratio):.3g} "
            f"(at most {MAX_RATE_RATIO:g} accepted){hint}"
        )


def apply_calibration(
    cal: Calibration,
    session: Session,
    mode: str = "track",
    params: ZeroTrackingParams | None = None,
    tension_known: ArrayLike | None = None,
) -> DriftCorrectedEstimate:
    """Cable tensions of a session with the chosen drift handling.

    Parameters
    ----------
    cal : Calibration
    session : Session
    mode : {'none', 'tare', 'track'}
        ``none``: the calibration's own zero; ``tare``: zero from the rest window at the
        start; ``track``: tare, then online tracking at every later rest period.
    params : ZeroTrackingParams, optional
    tension_known : array_like, shape (n_channels,), optional
        Tensions at the known state, N (default: the calibration's).

    Returns
    -------
    DriftCorrectedEstimate

    Raises
    ------
    ValueError
        The session's median sample rate differs from the calibration's by more than a
        factor :data:`MAX_RATE_RATIO` (e.g. times in ms written as s), ``mode`` is unknown, or
        ``tension_known`` is not ``n_channels`` finite tensions in [0, 1000] N.
    """
    check_sample_rate(cal, session)
    offset, measurements = offsets_for_session(cal, session, mode, params, tension_known)
    est = estimate_tensions(cal, session.counts, session.time, status=session.status, offset=offset)
    return DriftCorrectedEstimate(estimate=est, mode=mode, measurements=measurements)
