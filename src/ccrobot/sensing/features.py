"""Calibration features computed causally from a bracket's two gauge voltages.

For bracket channels ``j = 1, 2`` with terminal voltage ``v_j`` (V) and zero offset ``d_j``
(V, from the tare or the zero tracker), the feature vector is, in this order:

1. ``x_j = v_j - d_j`` for j = 1, 2: the zeroed gauge signals;
2. ``f_j - P_w(f_j)`` for each play width ``w`` in ``play_widths`` (V), then j: the
   Prandtl-Ishlinskii play (backlash) operator ``P_w(f)_k = max(f_k - w, min(f_k + w,
   P_w(f)_{k-1}))`` on the low-passed signal ``f_j``. It lies in [-w, w], says in which
   direction the signal last moved and how far, and is rate independent: the classic basis
   for hysteresis;
3. ``f_j - E_tau(f_j)`` for each creep time constant ``tau`` (s), then j: the signal minus its
   exponential moving average, a first-order creep basis;
4. ``D_c(g_j)`` for each Dahl closure ``c`` in ``dahl_closures`` (V), then j (none by
   default): the Dahl operator, the hysteresis law of a bonded gauge (docs/sensing.md, the
   sensing chain's step 4): after each step ``dg`` of its input, ``D <- sgn(dg) + (D -
   sgn(dg)) exp(-|dg| / c)``, in [-1, 1]. A loop's branch approaches its end exponentially
   over the travelled signal, which a few play operators only approximate piecewise (and the
   approximation's weights fitted on one set of strokes do not carry to another). Its input
   ``g_j`` is ``f_j`` through a play operator of half-width ``dahl_deadband`` (V): the
   remaining noise of ``f_j`` would otherwise move it at rest (every step counts, however
   small).

``f_j`` is ``v_j`` through a first-order low-pass of cutoff ``prefilter_cutoff`` (Hz), so that
noise does not drive the play operators. Features 2 and 3 use ``v_j`` itself and so do not
depend on the zero offset. All operators start from the first valid sample and skip
flagged samples (their state is held).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray


@dataclass(frozen=True)
class FeatureSpec:
    """Which features a calibration model uses.

    Parameters
    ----------
    play_widths : tuple of float
        Play-operator widths, V. Empty: no hysteresis features.
    creep_time_constants : tuple of float
        Moving-average time constants, s. Empty: no creep features.
    prefilter_cutoff : float
        Cutoff of the low-pass before the play and creep operators, Hz.
    dahl_closures : tuple of float
        Closure lengths of the Dahl operators, V. Empty (default): no Dahl features.
    dahl_deadband : float
        Half-width of the play operator before the Dahl operators, V (> 0).
    """

    play_widths: tuple[float, ...] = (0.05, 0.15, 0.4)
    creep_time_constants: tuple[float, ...] = (2.0, 10.0)
    prefilter_cutoff: float = 20.0
    dahl_closures: tuple[float, ...] = ()
    dahl_deadband: float = 0.002

    def __post_init__(self) -> None:
        object.__setattr__(self, "play_widths", tuple(float(w) for w in self.play_widths))
        object.__setattr__(
            self, "creep_time_constants", tuple(float(t) for t in self.creep_time_constants)
        )
        for w in self.play_widths:
            if not np.isfinite(w) or w <= 0.0:
                raise ValueError(f"FeatureSpec.play_widths must be > 0 V, got {w!r}")
        object.__setattr__(self, "dahl_closures", tuple(float(c) for c in self.dahl_closures))
        for c in self.dahl_closures:
            if not np.isfinite(c) or c <= 0.0:
                raise ValueError(f"FeatureSpec.dahl_closures must be > 0 V, got {c!r}")
        if not np.isfinite(self.dahl_deadband) or self.dahl_deadband <= 0.0:
            raise ValueError(f"FeatureSpec.dahl_deadband must be > 0 V, got {self.dahl_deadband!r}")
        for t in self.creep_time_constants:
            if not np.isfinite(t) or t <= 0.0:
                raise ValueError(f"FeatureSpec.creep_time_constants must be > 0 s, got {t!r}")
        if not np.isfinite(self.prefilter_cutoff) or self.prefilter_cutoff <= 0.0:
            raise ValueError(
                f"FeatureSpec.prefilter_cutoff must be > 0 Hz, got {self.prefilter_cutoff!r}"
            )

    @classmethod
    def signals_only(cls) -> FeatureSpec:
        """Only the zeroed gauge signals (for linear and polynomial fits)."""
        return cls(play_widths=(), creep_time_constants=())

    @property
    def n_features(self) -> int:
        """Features per bracket: 2 * (1 + len(play_widths) + len(creep_time_constants) +
        len(dahl_closures))."""
        n = len(self.play_widths) + len(self.creep_time_constants) + len(self.dahl_closures)
        return 2 * (1 + n)

    @property
    def n_state(self) -> int:
        """Operator state entries per channel (see :func:`initial_feature_state`)."""
        return 4 + len(self.play_widths) + len(self.creep_time_constants) + len(self.dahl_closures)

    def names(self) -> list[str]:
        """Feature names in order, e.g. ``['x1_V', 'x2_V', 'play0.05V_1', ...]``."""
        out = ["x1_V", "x2_V"]
        out += [f"play{w:g}V_{j}" for w in self.play_widths for j in (1, 2)]
        out += [f"creep{t:g}s_{j}" for t in self.creep_time_constants for j in (1, 2)]
        out += [f"dahl{c:g}V_{j}" for c in self.dahl_closures for j in (1, 2)]
        return out


def initial_feature_state(spec: FeatureSpec, n_channels: int) -> NDArray[np.float64]:
    """Operator state before the first sample, shape (n_channels, spec.n_state).

    Columns: [initialised flag, time of last update (s), low-passed signal (V), play states
    (V) ..., moving averages (V) ..., the Dahl input g (V), Dahl states (-) ...]. All zero:
    not initialised.
    """
    return np.zeros((n_channels, spec.n_state))


@njit(cache=True)
def _update_channel(state, v, t, widths, taus, closures, deadband, tau_pre):  # pragma: no cover
    # Advance one channel's operators by one sample (the features are read from state).
    nw, nt = widths.size, taus.size
    if state[0] == 0.0:
        state[0] = 1.0
        state[1] = t
        state[2] = v
        for k in range(nw):
            state[3 + k] = v
        for k in range(nt):
            state[3 + nw + k] = v
        state[3 + nw + nt] = v
        for k in range(closures.size):
            state[4 + nw + nt + k] = 0.0
        return
    dt = t - state[1]
    state[1] = t
    f = state[2] + (v - state[2]) * (1.0 - np.exp(-dt / tau_pre))
    state[2] = f
    for k in range(widths.size):
        p = state[3 + k]
        lo = f - widths[k]
        hi = f + widths[k]
        if p < lo:
            p = lo
        elif p > hi:
            p = hi
        state[3 + k] = p
    base = 3 + nw
    for k in range(nt):
        e = state[base + k]
        state[base + k] = e + (f - e) * (1.0 - np.exp(-dt / taus[k]))
    if closures.size == 0:
        return
    g_old = state[3 + nw + nt]
    g = min(max(g_old, f - deadband), f + deadband)
    state[3 + nw + nt] = g
    dg = g - g_old
    if dg != 0.0:
        target = 1.0 if dg > 0.0 else -1.0
        for k in range(closures.size):
            i = 4 + nw + nt + k
            state[i] = target + (state[i] - target) * np.exp(-abs(dg) / closures[k])


@njit(cache=True)
def features_kernel(
    volts, time, offset, valid, widths, taus, closures, deadband, tau_pre, state, out
):  # pragma: no cover
    """Features of every bracket for every sample, in place into ``out`` and ``state``.

    volts (n, n_ch) V; time (n,) s; offset (n, n_ch) V; valid (n, n_ch) bool;
    state (n_ch, n_state) is advanced; out (n, n_b, n_f) receives the features.
    Samples where a channel is invalid hold that channel's state; their features are
    computed from the held state (the caller marks the bracket invalid).
    """
    n, n_ch = volts.shape
    nw = widths.size
    nt = taus.size
    for i in range(n):
        for c in range(n_ch):
            if valid[i, c]:
                _update_channel(
                    state[c], volts[i, c], time[i], widths, taus, closures, deadband, tau_pre
                )
        for b in range(n_ch // 2):
            for j in range(2):
                c = 2 * b + j
                s = state[c]
                v = volts[i, c] if valid[i, c] else s[2]
                out[i, b, j] = v - offset[i, c]
                for k in range(nw):
                    out[i, b, 2 + 2 * k + j] = s[2] - s[3 + k]
                for k in range(nt):
                    out[i, b, 2 + 2 * nw + 2 * k + j] = s[2] - s[3 + nw + k]
                for k in range(closures.size):
                    out[i, b, 2 + 2 * (nw + nt) + 2 * k + j] = s[4 + nw + nt + k]


def _writable(a) -> NDArray[np.float64]:
    """``a`` as a contiguous, writeable float64 array (a copy where it is read-only): a
    read-only array is another argument type to numba, which compiled ``features_kernel``
    once more for each read-only combination of its arguments (1 s of CPU each)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


def features_from_volts(
    spec: FeatureSpec,
    volts: NDArray,
    time: NDArray,
    offset: NDArray | None = None,
    valid: NDArray | None = None,
) -> NDArray[np.float64]:
    """Features of every bracket over a recording (a fresh operator state at the start).

    Parameters
    ----------
    spec : FeatureSpec
    volts : ndarray, shape (n_samples, n_channels)
        Gauge voltages, V (NaN allowed where ``valid`` is False).
    time : ndarray, shape (n_samples,)
        Sample times, s, strictly increasing.
    offset : ndarray, shape (n_channels,) or (n_samples, n_channels), optional
        Zero offset subtracted from the signals, V; zero when omitted.
    valid : ndarray of bool, shape (n_samples, n_channels), optional
        Usable samples; all finite samples when omitted.

    Returns
    -------
    features : ndarray, shape (n_samples, n_brackets, spec.n_features)
    """
    v = _writable(volts)
    n, n_ch = v.shape
    t = _writable(time)
    off = np.zeros(n_ch) if offset is None else np.asarray(offset, dtype=float)
    off = _writable(np.broadcast_to(off, v.shape))
    ok = np.isfinite(v) if valid is None else np.asarray(valid, dtype=bool) & np.isfinite(v)
    out = np.empty((n, n_ch // 2, spec.n_features))
    features_kernel(
        v,
        t,
        off,
        np.ascontiguousarray(ok),
        np.asarray(spec.play_widths, dtype=float),
        np.asarray(spec.creep_time_constants, dtype=float),
        np.asarray(spec.dahl_closures, dtype=float),
        float(spec.dahl_deadband),
        1.0 / (2.0 * np.pi * spec.prefilter_cutoff),
        initial_feature_state(spec, n_ch),
        out,
    )
    return out
