"""Sensor models of the simulated bench, each seeded and sampled at its own rate.

==================  =========  ==============================================================
sensor              rate       model (defaults; docs/twin.md)
==================  =========  ==============================================================
cable tension       1 kHz      the ``ccrobot.sensing`` chain: four seeded motor brackets
                               (lever rule, nonlinearity, hysteresis, creep, temperature,
                               session drift, bridge noise) -> EL3164 counts -> a linear
                               calibration fitted on the simulated calibration protocol,
                               tared at the run's rest window (pretension known)
encoder             1 kHz      capstan angle quantised: 2048 counts/rev (512-line quadrature)
                               x 12:1 gear on a 4 mm capstan = 1.02 um of cable per count
ATI Nano17          1 kHz      SI-12-0.12: range Fx, Fy 12 N, Fz 17 N, T 120 N mm; resolution
                               1/320 N, 1/64 N mm (quantised); white noise 1 count RMS; bias
                               N(0, 0.05 N | 0.25 N mm) drifting linearly at N(0, 2e-4 N/s |
                               1e-3 N mm/s); out-of-range axes clip and are flagged
optical tracker     20 Hz      MicronTracker-like: tip position noise 0.10 mm RMS per axis,
                               orientation noise 0.10 deg RMS per axis (rotation vector)
==================  =========  ==============================================================

Every ``measure_*`` function takes ``rng=None`` for an ideal (noise-free, unquantised) sensor.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ccrobot.sensing import (
    ChannelLayout,
    FitOptions,
    Session,
    apply_calibration,
    counts_from_voltage,
    fit_calibration,
)
from ccrobot.twin.bracket import (
    draw_session_conditions,
    make_drive_unit,
    strain_from_tension,
    voltage_from_strain,
)
from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol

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


def measure_encoder(travel, spec: EncoderSpec = EncoderSpec(), rng=None):
    """Encoder reading of capstan travel (n, 4) [m] -> (travel [m], counts int64)."""
    t = np.asarray(travel, dtype=float)
    if rng is None:
        return t.copy(), np.round(t / spec.resolution).astype(np.int64)
    counts = np.round(t / spec.resolution).astype(np.int64)
    return counts * spec.resolution, counts


def measure_wrench(wrench, time, spec: Nano17Spec = Nano17Spec(), rng=None):
    """Nano17 reading of the base wrench (n, 6) [N, N m] at ``time`` (n,) [s].

    Returns (reading (n, 6), saturated (n, 6) bool, bias (n, 6))."""
    w = np.asarray(wrench, dtype=float)
    t = np.asarray(time, dtype=float) - float(np.asarray(time)[0])
    if rng is None:
        return w.copy(), np.abs(w) > spec.range, np.zeros_like(w)
    b0 = rng.normal(0, 1, 6) * np.array(3 * (spec.bias_force_rms,) + 3 * (spec.bias_torque_rms,))
    rate = rng.normal(0, 1, 6) * np.array(
        3 * (spec.drift_force_rms,) + 3 * (spec.drift_torque_rms,)
    )
    bias = b0[None, :] + rate[None, :] * t[:, None]
    raw = w + bias + rng.normal(0, 1, w.shape) * spec.noise_counts * spec.resolution
    sat = np.abs(raw) > spec.range
    raw = np.clip(raw, -spec.range, spec.range)
    return np.round(raw / spec.resolution) * spec.resolution, sat, bias


def measure_tip_pose(T_tip, spec: TrackerSpec = TrackerSpec(), rng=None):
    """Tracker reading of tip poses (n, 4, 4) [m]: noisy position and orientation."""
    T = np.array(T_tip, dtype=float)
    if rng is None:
        return T
    n = T.shape[0]
    T[:, :3, 3] += rng.normal(0, spec.position_noise, (n, 3))
    dR = Rotation.from_rotvec(rng.normal(0, spec.orientation_noise, (n, 3))).as_matrix()
    T[:, :3, :3] = dR @ T[:, :3, :3]
    return T


@functools.lru_cache(maxsize=4)
def tension_calibration(unit_seed: int = 0):
    """The drive unit (seeded) and its linear calibration, fitted on 4 simulated 30 s
    calibration sessions of the sensing protocol (about 2 s)."""
    unit = make_drive_unit(seed=unit_seed)
    sessions = simulate_protocol(unit, ProtocolParams(n_sessions=4, duration=30.0), seed=unit_seed)
    fit = fit_calibration(sessions, FitOptions(candidates=("linear",)))
    return unit, fit.calibration


def measure_tensions(tension, time, known_state, known_tension, rng=None, unit_seed: int = 0):
    """Calibrated tension estimates (n, 8) [N] from true tensions (n, 8) [N] at ``time`` (n,)
    [s] through the sensing chain, tared over ``known_state`` (robot at home, cables at
    ``known_tension`` (8,) [N]: the home state the bench is set to before a run). Returns
    (tension_N, counts, status); ideal: counts and status None."""
    t_true = np.asarray(tension, dtype=float)
    if rng is None:
        return t_true.copy(), None, None
    unit, cal = tension_calibration(unit_seed)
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
