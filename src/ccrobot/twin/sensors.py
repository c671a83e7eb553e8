"""Sensor models of the simulated bench, each seeded and sampled at its own rate.

==================  =========  ==============================================================
sensor              rate       model (defaults; docs/twin.md)
==================  =========  ==============================================================
cable tension       1 kHz      the ``ccrobot.sensing`` chain: four seeded motor brackets
                               (lever rule, nonlinearity, hysteresis, creep, temperature,
                               session drift, bridge noise) -> EL3164 counts -> a
                               calibration fitted on simulated calibration sessions
                               (``linear``; ``quad_hyst`` for the perception protocols:
                               quadratic in the signals, Dahl hysteresis operators, on
                               sessions with bench strokes), tared at the run's rest window
                               (pretension known)
encoder             1 kHz      capstan angle quantised: 2048 counts/rev (512-line quadrature)
                               x 12:1 gear on a 4 mm capstan = 1.02 um of cable per count
ATI Nano17          1 kHz      SI-12-0.12: range Fx, Fy 12 N, Fz 17 N, T 120 N mm; resolution
                               1/320 N, 1/64 N mm (quantised); white noise 1 count RMS; bias
                               N(0, 0.05 N | 0.25 N mm) drifting linearly at N(0, 2e-4 N/s |
                               1e-3 N mm/s); out-of-range axes clip and are flagged
optical tracker     20 Hz      MicronTracker-like: tip position noise 0.10 mm RMS per axis,
                               orientation noise 0.10 deg RMS per axis (rotation vector)
==================  =========  ==============================================================

Every sensor is an object that can be stepped one sample at a time (``sensor.step(truth, t)``,
what a live loop does) or run over a trajectory (``sensor.measure(truths, times)``); with the
same seed the two give bitwise the same readings (tests/twin/test_twin_sensors.py). Each draws
its noise per sample, in sample order. ``rng=None`` gives an ideal (noise-free, unquantised)
sensor.

The ``measure_*`` functions are the trajectory forms that :func:`ccrobot.twin.run_protocol`
uses. ``measure_encoder`` and ``measure_wrench`` are :class:`Encoder` and :class:`Nano17`.
``measure_tip_pose`` and ``measure_tensions`` draw their noise in blocks (every position,
then every orientation; bracket by bracket), the order the Table 2 sessions were made with,
kept so that those sessions and Table 2 do not change; :class:`Tracker` and
:class:`GaugeChain` are the same models with per-sample draws (same statistics, another
realisation for the same seed).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ccrobot.sensing import (
    ChannelLayout,
    FeatureSpec,
    FitOptions,
    Session,
    apply_calibration,
    counts_from_voltage,
    fit_calibration,
)
from ccrobot.sensing.el3164 import STATUS_TXPDO_TOGGLE
from ccrobot.twin.bracket import (
    DriveUnit,
    SessionConditions,
    draw_session_conditions,
    initial_strain_state,
    make_drive_unit,
    strain_from_tension,
    voltage_from_strain,
)
from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol

__all__ = [
    "ENCODER_RATE",
    "FT_RATE",
    "GAUGE_RATE",
    "TRACKER_RATE",
    "Encoder",
    "EncoderSpec",
    "GaugeChain",
    "Nano17",
    "Nano17Spec",
    "Tracker",
    "TrackerSpec",
    "measure_encoder",
    "BENCH_CALIBRATION_PROTOCOL",
    "BENCH_FEATURES",
    "CALIBRATION_KINDS",
    "PAPER_CALIBRATION_PROTOCOL",
    "calibration_fit",
    "calibration_setup",
    "measure_tensions",
    "measure_tip_pose",
    "measure_wrench",
    "tension_calibration",
]

GAUGE_RATE = 1000.0
ENCODER_RATE = 1000.0
FT_RATE = 1000.0
TRACKER_RATE = 20.0


@dataclass(frozen=True)
class EncoderSpec:
    """Capstan encoder: ``counts_per_rev`` at the motor, ``gear`` ratio, capstan radius [m]."""

    counts_per_rev: int = 2048
    gear: float = 12.0
    capstan_radius: float = 4.0e-3

    @property
    def resolution(self) -> float:
        """Cable travel per count [m]."""
        return 2 * math.pi * self.capstan_radius / (self.counts_per_rev * self.gear)


@dataclass(frozen=True)
class Nano17Spec:
    """ATI Nano17 SI-12-0.12 (SI units: N, N m, s)."""

    force_range: tuple = (12.0, 12.0, 17.0)
    torque_range: float = 0.120
    force_resolution: float = 1.0 / 320.0
    torque_resolution: float = 1.0 / 64.0 * 1e-3
    noise_counts: float = 1.0
    bias_force_rms: float = 0.05
    bias_torque_rms: float = 0.25e-3
    drift_force_rms: float = 2e-4
    drift_torque_rms: float = 1e-6

    @property
    def range(self) -> np.ndarray:
        return np.array([*self.force_range, *(3 * (self.torque_range,))])

    @property
    def resolution(self) -> np.ndarray:
        return np.array(3 * (self.force_resolution,) + 3 * (self.torque_resolution,))


@dataclass(frozen=True)
class TrackerSpec:
    """Optical tracker noise: position [m] and orientation [rad], RMS per axis."""

    position_noise: float = 0.10e-3
    orientation_noise: float = math.radians(0.10)


class Encoder:
    """Capstan encoder: cable travel quantised to whole counts (no noise; ``rng`` None: the
    unquantised travel).

    ``measure(travel (n, 4) [m])`` and ``step(travel (4,) [m], t)`` return
    (travel [m], counts int64) of the same leading shape.
    """

    def __init__(self, spec: EncoderSpec = EncoderSpec(), rng=None) -> None:
        self.spec, self.ideal = spec, rng is None

    def measure(self, travel, time=None):
        t = np.asarray(travel, dtype=float)
        counts = np.round(t / self.spec.resolution).astype(np.int64)
        return (t.copy() if self.ideal else counts * self.spec.resolution), counts

    def step(self, travel, t=None):
        return self.measure(travel)


class Nano17:
    """ATI Nano17 with bias drift: the bias and its drift rate are drawn when the sensor is
    made, white noise per sample; the drift runs from the first sample's time.

    ``measure(wrench (n, 6), time (n,))`` and ``step(wrench (6,), t)`` return
    (reading, saturated bool, bias) of the same leading shape [N, N m].
    """

    def __init__(self, spec: Nano17Spec = Nano17Spec(), rng=None) -> None:
        self.spec, self.rng, self.t0 = spec, rng, None
        if rng is not None:
            s = spec
            self.b0 = rng.normal(0, 1, 6) * np.array(3 * (s.bias_force_rms,) + 3 * (s.bias_torque_rms,))
            self.rate = rng.normal(0, 1, 6) * np.array(
                3 * (s.drift_force_rms,) + 3 * (s.drift_torque_rms,)
            )

    def measure(self, wrench, time):
        spec, rng = self.spec, self.rng
        w = np.asarray(wrench, dtype=float)
        time = np.asarray(time, dtype=float)
        if rng is None:
            return w.copy(), np.abs(w) > spec.range, np.zeros_like(w)
        if self.t0 is None:
            self.t0 = float(time[0])
        t = time - self.t0
        bias = self.b0[None, :] + self.rate[None, :] * t[:, None]
        raw = w + bias + rng.normal(0, 1, w.shape) * spec.noise_counts * spec.resolution
        sat = np.abs(raw) > spec.range
        raw = np.clip(raw, -spec.range, spec.range)
        return np.round(raw / spec.resolution) * spec.resolution, sat, bias

    def step(self, wrench, t):
        reading, sat, bias = self.measure(np.asarray(wrench, dtype=float)[None], [t])
        return reading[0], sat[0], bias[0]


class Tracker:
    """Optical tracker: per sample, position noise (3,) then orientation noise (3,) (a
    rotation vector applied on the left).

    ``measure(T_base_tip (n, 4, 4))`` and ``step(T_base_tip (4, 4), t)`` return the measured
    poses [m], same shape.
    """

    def __init__(self, spec: TrackerSpec = TrackerSpec(), rng=None) -> None:
        self.spec, self.rng = spec, rng

    def measure(self, T_base_tip, time=None):
        T = np.array(T_base_tip, dtype=float)
        if self.rng is None:
            return T
        z = self.rng.normal(0, 1, (T.shape[0], 6))
        T[:, :3, 3] += self.spec.position_noise * z[:, :3]
        dR = Rotation.from_rotvec(self.spec.orientation_noise * z[:, 3:]).as_matrix()
        T[:, :3, :3] = dR @ T[:, :3, :3]
        return T

    def step(self, T_base_tip, t=None):
        return self.measure(np.asarray(T_base_tip, dtype=float)[None])[0]


def measure_encoder(travel, spec: EncoderSpec = EncoderSpec(), rng=None):
    """Encoder reading of capstan travel (n, 4) [m] -> (travel [m], counts int64)."""
    return Encoder(spec, rng).measure(travel)


def measure_wrench(wrench, time, spec: Nano17Spec = Nano17Spec(), rng=None):
    """Nano17 reading of the base wrench (n, 6) [N, N m] at ``time`` (n,) [s].

    Returns (reading (n, 6), saturated (n, 6) bool, bias (n, 6))."""
    return Nano17(spec, rng).measure(wrench, time)


def measure_tip_pose(T_tip, spec: TrackerSpec = TrackerSpec(), rng=None):
    """Tracker reading of tip poses (n, 4, 4) [m]: noisy position and orientation, drawn in
    blocks (every position, then every orientation; see the module note)."""
    T = np.array(T_tip, dtype=float)
    if rng is None:
        return T
    n = T.shape[0]
    T[:, :3, 3] += rng.normal(0, spec.position_noise, (n, 3))
    dR = Rotation.from_rotvec(rng.normal(0, spec.orientation_noise, (n, 3))).as_matrix()
    T[:, :3, :3] = dR @ T[:, :3, :3]
    return T


#: Calibration kinds the bench's gauge chain can be read through (``ccrobot.sensing``).
CALIBRATION_KINDS = ("linear", "linear_hyst", "quad_hyst")

#: The paper's protocol as the bench first ran it: four 30 s sessions (``linear``,
#: ``linear_hyst``: the calibrations the Table 2 figures and earlier figures were made with).
PAPER_CALIBRATION_PROTOCOL = ProtocolParams(n_sessions=4, duration=30.0)

#: The bench's calibration sessions for ``quad_hyst``: the paper's protocol with half of its
#: cycles bench strokes (all four rigs at once, at the bench's pretension, amplitudes and
#: rates, with holds and a reversal: ``ccrobot.twin.calibration_rig``), six 30 s sessions.
BENCH_CALIBRATION_PROTOCOL = ProtocolParams(
    n_sessions=6, duration=30.0, bench_stroke_probability=0.5
)

#: The features of ``quad_hyst`` on the bench: the default play and creep operators and Dahl
#: operators whose closures span the gauges' (8 % of full-scale strain, ~0.5 V at the
#: transmitter: docs/sensing.md; 0.25-1 V for the brackets' scatter and the gain).
BENCH_FEATURES = FeatureSpec(dahl_closures=(0.25, 0.5, 1.0))


def calibration_setup(kind: str) -> tuple[ProtocolParams, FitOptions]:
    """The calibration protocol and fit options of the bench's calibration ``kind``."""
    if kind not in CALIBRATION_KINDS:
        raise ValueError(f"calibration kind {kind!r}: must be one of {', '.join(CALIBRATION_KINDS)}")
    if kind == "quad_hyst":
        return BENCH_CALIBRATION_PROTOCOL, FitOptions(candidates=(kind,), features=BENCH_FEATURES)
    return PAPER_CALIBRATION_PROTOCOL, FitOptions(candidates=(kind,))


@functools.lru_cache(maxsize=8)
def calibration_fit(unit_seed: int = 0, kind: str = "linear"):
    """(drive unit, calibration sessions, FitResult): the drive unit (seeded) and the
    calibration of ``kind`` fitted on the simulated sessions of :func:`calibration_setup`
    (a few seconds), scored on the sessions it held out."""
    protocol, options = calibration_setup(kind)
    unit = make_drive_unit(seed=unit_seed)
    sessions = simulate_protocol(unit, protocol, seed=unit_seed)
    fit = fit_calibration(sessions, options)
    return unit, tuple(sessions), fit


def tension_calibration(unit_seed: int = 0, kind: str = "linear"):
    """The drive unit (seeded) and its calibration of ``kind`` (:func:`calibration_fit`)."""
    unit, _, fit = calibration_fit(unit_seed, kind)
    return unit, fit.calibration


def measure_tensions(
    tension,
    time,
    known_state,
    known_tension,
    rng=None,
    unit_seed: int = 0,
    calibration: str = "linear",
):
    """Calibrated tension estimates (n, 8) [N] from true tensions (n, 8) [N] at ``time`` (n,)
    [s] through the sensing chain and the ``calibration`` kind (:data:`CALIBRATION_KINDS`),
    tared over ``known_state`` (robot at home, cables at ``known_tension`` (8,) [N]: the
    home state the bench is set to before a run). Returns (tension_N, counts, status);
    ideal: counts and status None."""
    t_true = np.asarray(tension, dtype=float)
    if rng is None:
        return t_true.copy(), None, None
    unit, cal = tension_calibration(unit_seed, calibration)
    layout = ChannelLayout(4)
    volts = np.empty_like(t_true)
    for k, params in enumerate(unit.brackets):
        ia, ib = layout.bracket_tension_index[k]
        cond = draw_session_conditions(unit.drift, rng)
        strain = strain_from_tension(params, t_true[:, [ia, ib]], time, cond)
        g = layout.bracket_gauges[k]
        volts[:, g[0] : g[1] + 1] = voltage_from_strain(params, strain, rng)
    counts, status = counts_from_voltage(volts)
    session = Session(
        "twin",
        np.asarray(time, dtype=float),
        counts,
        status,
        known_state=np.asarray(known_state, dtype=bool),
    )
    est = apply_calibration(
        cal, session, mode="tare", tension_known=np.broadcast_to(known_tension, (8,))
    )
    return np.asarray(est.estimate.tension), counts, status


class GaugeChain:
    """The drive unit's strain gauges through the EL3164: cable tensions -> counts, status.

    The session conditions of every bracket (offsets, gain, drift, temperature) are drawn when
    the chain is made, in bracket order; the bridge noise per sample, all channels at once;
    the hysteresis/creep state and the EL3164 toggle bit carry over from sample to sample.

    Parameters
    ----------
    unit : DriveUnit, optional
        Default ``make_drive_unit(seed=unit_seed)``.
    rng : numpy.random.Generator, optional
        None: nominal conditions and no noise.
    unit_seed : int

    ``measure(tension (n, 8) [N], time (n,) [s])`` and ``step(tension (8,), t)`` return
    (counts int16, status uint16) of shape (n, C) / (C,), C = 2 per bracket.
    """

    def __init__(self, unit: DriveUnit | None = None, rng=None, unit_seed: int = 0) -> None:
        self.unit = make_drive_unit(seed=unit_seed) if unit is None else unit
        self.layout = ChannelLayout(len(self.unit.brackets))
        self.rng = rng
        self.conditions = [
            SessionConditions() if rng is None else draw_session_conditions(self.unit.drift, rng)
            for _ in self.unit.brackets
        ]
        self.state = [initial_strain_state() for _ in self.unit.brackets]
        self.t0: float | None = None
        self.n_seen = 0

    def measure(self, tension, time):
        tension = np.asarray(tension, dtype=float)
        time = np.asarray(time, dtype=float)
        if self.t0 is None:
            self.t0 = float(time[0])
        n, C = time.size, self.layout.n_channels
        z = np.zeros((n, C)) if self.rng is None else self.rng.normal(0, 1, (n, C))
        volts = np.empty((n, C))
        for k, params in enumerate(self.unit.brackets):
            ia, ib = self.layout.bracket_tension_index[k]
            strain = strain_from_tension(
                params,
                tension[:, [ia, ib]],
                time,
                self.conditions[k],
                state=self.state[k],
                t0=self.t0,
            )
            g0, g1 = self.layout.bracket_gauges[k]
            noise = params.noise_voltage_rms * z[:, g0 : g1 + 1]
            volts[:, g0 : g1 + 1] = voltage_from_strain(params, strain) + noise
        counts, status = counts_from_voltage(volts)
        odd = ((self.n_seen + np.arange(n)) % 2 == 1)[:, None]  # the toggle runs on
        keep = np.uint16(0xFFFF ^ STATUS_TXPDO_TOGGLE)
        status = np.where(odd, status | STATUS_TXPDO_TOGGLE, status & keep)
        self.n_seen += n
        return counts, status.astype(np.uint16)

    def step(self, tension, t):
        counts, status = self.measure(np.asarray(tension, dtype=float)[None], [t])
        return counts[0], status[0]
