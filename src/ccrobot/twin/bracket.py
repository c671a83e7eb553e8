"""Physical model of the sensing chain: cable tension -> bracket strain -> bridge -> volts.

Each motor sits in a 3D-printed bracket whose two lateral faces are thin-walled beams with one
strain gauge glued on each face. The model, from load to terminal voltage:

1. **Reaction force on the motor.** The capstan's two cables leave towards the robot (+x) on
   opposite sides of the shaft, because the antagonistic pair is wound in opposite senses: the
   upper-post cable leaves at ``y = +r_c`` and the lower-post cable at ``y = -r_c``
   (``r_c``: capstan radius). Both pull the motor along +x.
2. **Load share of the faces (lever rule).** The motor clamp is stiff compared with the two
   faces at ``y = +w`` and ``y = -w``, so a force ``F`` at lateral offset ``y_c`` splits into
   ``F (w + y_c) / (2 w)`` on the +y face and ``F (w - y_c) / (2 w)`` on the -y face. A cable
   therefore loads "its" face more: this is what makes both tensions of a pair observable
   from the two gauges (the two cables' sum is observed well, their difference less well:
   the condition number of :func:`compliance_from_params` says how much noise is amplified).
3. **Bending strain at the gauge.** Each face bends as a cantilever with the load a height
   ``l_c`` above the gauge (the upper and lower winding posts sit at different heights), so
   the surface strain is ``6 P l_c / (E b t^2)``. Together: ``strain = S @ [T_upper, T_lower]``
   with the 2x2 compliance ``S``.
4. **What a printed bracket with glued gauges adds** (all relative to the full-scale strain
   ``strain_fs = max(S) * full_scale_tension``): a quadratic nonlinearity, a rate-independent
   Dahl-type hysteresis whose state follows the direction of motion, first-order creep of the
   adhesive and polymer, a temperature-dependent apparent strain and sensitivity, a zero
   offset and sensitivity change from session to session, and a slow zero drift in a session.
5. **Quarter bridge and transmitter.** ``V_bridge = V_ex / 4 * GF e / (1 + GF e / 2)``; the
   strain transmitter outputs ``V_offset + G * V_bridge`` plus white noise, 0...10 V into the
   EL3164 (see :mod:`ccrobot.sensing.el3164`).

The numbers are lumped, order-of-magnitude values for a PLA bracket and a BF1K-3EB
(1 kOhm, gauge factor about 2) gauge; they are not a finite-element model of the real part.
docs/sensing.md lists every default and where it comes from.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from ccrobot.twin.bracket_drift import (
    REFERENCE_TEMPERATURE,
    DriftParams,
    SessionConditions,
    _require,
    draw_session_conditions,
)

__all__ = [
    "REFERENCE_TEMPERATURE",
    "BracketParams",
    "DriftParams",
    "DriveUnit",
    "SessionConditions",
    "compliance_from_params",
    "draw_session_conditions",
    "full_scale_strain",
    "initial_strain_state",
    "make_drive_unit",
    "strain_from_tension",
    "voltage_from_strain",
    "voltage_per_newton",
]


@dataclass(frozen=True)
class BracketParams:
    """One motor bracket with its two gauges and transmitter channels (SI units).

    Parameters
    ----------
    capstan_radius : float
        Lateral offset of each cable's tangent point from the shaft axis, m.
    face_half_spacing : float
        Half the distance between the two gauged faces, m. Must exceed ``capstan_radius``.
    lever_arm_upper, lever_arm_lower : float
        Height of the upper / lower winding post's cable above the gauge centre, m.
    face_width, face_thickness : float
        Width and wall thickness of a face at the gauge, m.
    youngs_modulus : float
        Modulus of the printed material, Pa.
    gauge_factor : float
        Strain-gauge factor, dimensionless.
    excitation_voltage : float
        Bridge excitation, V.
    amplifier_gain : float
        Transmitter gain, V/V.
    output_offset_voltage : float
        Transmitter output at zero strain, V.
    full_scale_tension : float
        Tension that defines the full-scale strain for the relative parameters below, N.
    nonlinearity : float
        Relative sensitivity change at full-scale strain (quadratic term), dimensionless.
    hysteresis : float
        Half-width of the hysteresis loop over the full-scale strain, dimensionless.
    hysteresis_closure : float
        Strain travel over which the loop closes after a reversal, over full-scale strain.
    creep : float
        Creep strain at equilibrium over elastic strain, dimensionless.
    creep_time_constant : float
        Creep time constant, s.
    thermal_apparent_strain : float
        Apparent strain per kelvin from expansion mismatch of gauge and bracket, 1/K.
    thermal_sensitivity : float
        Relative sensitivity change per kelvin (the polymer softens when warm), 1/K.
    noise_voltage_rms : float
        White noise at the transmitter output over the 1 kHz sampling bandwidth, V.
    """

    capstan_radius: float = 4.0e-3
    face_half_spacing: float = 10.0e-3
    lever_arm_upper: float = 3.5e-3
    lever_arm_lower: float = 2.5e-3
    face_width: float = 8.0e-3
    face_thickness: float = 2.5e-3
    youngs_modulus: float = 2.4e9
    gauge_factor: float = 2.0
    excitation_voltage: float = 5.0
    amplifier_gain: float = 2000.0
    output_offset_voltage: float = 1.5
    full_scale_tension: float = 10.0
    nonlinearity: float = -0.03
    hysteresis: float = 0.012
    hysteresis_closure: float = 0.08
    creep: float = 0.01
    creep_time_constant: float = 8.0
    thermal_apparent_strain: float = 3.0e-6
    thermal_sensitivity: float = 3.0e-3
    noise_voltage_rms: float = 3.0e-3

    def __post_init__(self) -> None:
        for name in (
            "capstan_radius",
            "face_half_spacing",
            "lever_arm_upper",
            "lever_arm_lower",
            "face_width",
            "face_thickness",
            "youngs_modulus",
            "gauge_factor",
            "excitation_voltage",
            "amplifier_gain",
            "full_scale_tension",
            "hysteresis_closure",
            "creep_time_constant",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"BracketParams.{name} must be finite and > 0, got {value!r}")
        if self.capstan_radius >= self.face_half_spacing:
            raise ValueError(
                "BracketParams.capstan_radius must be < face_half_spacing "
                f"({self.face_half_spacing} m), got {self.capstan_radius} m"
            )
        _require("BracketParams.output_offset_voltage", self.output_offset_voltage, 0.0, 10.0)
        _require("BracketParams.nonlinearity", self.nonlinearity, -0.5, 0.5)
        _require("BracketParams.hysteresis", self.hysteresis, 0.0, 0.5)
        _require("BracketParams.creep", self.creep, 0.0, 0.5)
        _require("BracketParams.noise_voltage_rms", self.noise_voltage_rms, 0.0, 1.0)
        for name in ("thermal_apparent_strain", "thermal_sensitivity"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"BracketParams.{name} must be finite, got {value!r}")

    def ideal(self) -> BracketParams:
        """The same bracket without nonlinearity, hysteresis, creep, temperature or noise."""
        return replace(
            self,
            nonlinearity=0.0,
            hysteresis=0.0,
            creep=0.0,
            thermal_apparent_strain=0.0,
            thermal_sensitivity=0.0,
            noise_voltage_rms=0.0,
        )


def compliance_from_params(params: BracketParams) -> NDArray[np.float64]:
    """Gauge strain per cable tension, the 2x2 matrix ``S`` with ``strain = S @ tension``.

    Parameters
    ----------
    params : BracketParams

    Returns
    -------
    S : ndarray, shape (2, 2)
        Rows: (+y face gauge, -y face gauge); columns: (upper-post cable, lower-post cable);
        strain per newton, 1/N.

    Notes
    -----
    ``S[j, c] = 6 l_c / (E b t^2) * (w + s_j y_c) / (2 w)`` with ``s = (+1, -1)`` for the
    faces and ``y_c = (+r_c, -r_c)`` for the cables (lever rule, then cantilever bending).

    Examples
    --------
    >>> S = compliance_from_params(BracketParams())
    >>> bool(S[0, 0] > S[1, 0] and S[1, 1] > S[0, 1])
    True
    """
    p = params
    bending = 6.0 / (p.youngs_modulus * p.face_width * p.face_thickness**2)
    lever = np.array([p.lever_arm_upper, p.lever_arm_lower])
    y_cable = np.array([p.capstan_radius, -p.capstan_radius])
    side = np.array([1.0, -1.0])
    share = (p.face_half_spacing + side[:, None] * y_cable[None, :]) / (2.0 * p.face_half_spacing)
    return bending * share * lever[None, :]


def full_scale_strain(params: BracketParams) -> float:
    """Strain that the relative nonidealities refer to: ``max(S) * full_scale_tension``."""
    return float(np.max(compliance_from_params(params)) * params.full_scale_tension)


@njit(cache=True)
def _hysteresis_creep_kernel(strain, time, h_max, closure, creep, tau, state):  # pragma: no cover
    # One pass over the samples: Dahl hysteresis h (exact exponential approach to
    # +-h_max over the travelled strain) and first-order creep c (exact for a
    # piecewise-constant input). A sequential loop: the state depends on the whole history.
    # state (4, m), updated in place: h, c, previous strain, previous time (NaN: no sample
    # yet), so that a session can be fed in pieces (one sample at a time) with the same result.
    n, m = strain.shape
    out = np.empty((n, m))
    for j in range(m):
        h, c, prev, t_prev = state[0, j], state[1, j], state[2, j], state[3, j]
        for i in range(n):
            e = strain[i, j]
            if np.isnan(t_prev):  # the first sample of the session
                h = 0.0
                c = creep * e
                out[i, j] = e + c
            else:
                d = e - prev
                if d != 0.0:
                    target = h_max if d > 0.0 else -h_max
                    h = target + (h - target) * np.exp(-abs(d) / closure)
                a = np.exp(-(time[i] - t_prev) / tau)
                c = creep * e + (c - creep * e) * a
                out[i, j] = e + h + c
            prev = e
            t_prev = time[i]
        state[0, j], state[1, j], state[2, j], state[3, j] = h, c, prev, t_prev
    return out


def initial_strain_state() -> NDArray[np.float64]:
    """Hysteresis/creep state of a bracket's two gauges before the first sample, (4, 2)."""
    return np.full((4, 2), np.nan)


def strain_from_tension(
    params: BracketParams,
    tension: ArrayLike,
    time: ArrayLike,
    conditions: SessionConditions | None = None,
    *,
    state: NDArray[np.float64] | None = None,
    t0: float | None = None,
) -> NDArray[np.float64]:
    """Gauge strain of one bracket over a session, with all mechanical nonidealities.

    Parameters
    ----------
    params : BracketParams
    tension : array_like, shape (n_samples, 2)
        (upper-post, lower-post) cable tension, N. Negative values are treated as 0 (a cable
        cannot push).
    time : array_like, shape (n_samples,)
        Sample times, s, strictly increasing.
    conditions : SessionConditions, optional
        Session offsets, drift and temperature; nominal (none) when omitted.
    state : ndarray, shape (4, 2), optional
        Hysteresis/creep state from :func:`initial_strain_state`, updated in place: pass the
        same array with consecutive pieces of a session (e.g. one sample at a time) to get
        the result of one call over the whole session. Default: a fresh session.
    t0 : float, optional
        Session start [s] (drift and motor heating run from it); default ``time[0]``.

    Returns
    -------
    strain : ndarray, shape (n_samples, 2)
        Strain at the (+y, -y) gauge, including offset, drift and apparent thermal strain.
    """
    cond = SessionConditions() if conditions is None else conditions
    t_arr = np.asarray(time, dtype=float)
    load = np.clip(np.asarray(tension, dtype=float), 0.0, None)
    if load.ndim != 2 or load.shape[1] != 2 or t_arr.shape != (load.shape[0],):
        raise ValueError(
            f"tension must have shape (n, 2) and time shape (n,), got {load.shape} and "
            f"{t_arr.shape}"
        )
    if load.shape[0] > 1 and np.any(np.diff(t_arr) <= 0.0):
        raise ValueError("time must be strictly increasing")
    state = initial_strain_state() if state is None else state
    eps_fs = full_scale_strain(params)
    linear = load @ compliance_from_params(params).T
    mech = linear * (1.0 + params.nonlinearity * linear / eps_fs)
    t_rel = t_arr - (t_arr[0] if t0 is None else t0)
    temperature = cond.ambient_temperature + cond.motor_heating * (
        1.0 - np.exp(-t_rel / cond.motor_heating_time_constant)
    )
    d_temp = (temperature - REFERENCE_TEMPERATURE)[:, None]
    mech = mech * np.asarray(cond.gain)[None, :] * (1.0 + params.thermal_sensitivity * d_temp)
    loaded = _hysteresis_creep_kernel(
        np.ascontiguousarray(mech),
        np.ascontiguousarray(t_arr),
        params.hysteresis * eps_fs,
        params.hysteresis_closure * eps_fs,
        params.creep,
        params.creep_time_constant,
        state,
    )
    zero = (
        np.asarray(cond.offset_strain)[None, :]
        + np.asarray(cond.drift_rate)[None, :] * t_rel[:, None]
        + params.thermal_apparent_strain * d_temp
    )
    return loaded + zero


def voltage_from_strain(
    params: BracketParams, strain: ArrayLike, rng: np.random.Generator | None = None
) -> NDArray[np.float64]:
    """Transmitter output voltage for gauge strains (quarter bridge, then gain and offset).

    Parameters
    ----------
    params : BracketParams
    strain : array_like, any shape
        Gauge strain.
    rng : numpy.random.Generator, optional
        Source of the white output noise; noise-free when omitted.

    Returns
    -------
    voltage : ndarray, same shape as ``strain``
        Transmitter output, V (not yet clipped: the terminal does that).
    """
    e = np.asarray(strain, dtype=float)
    gf = params.gauge_factor
    bridge = params.excitation_voltage / 4.0 * gf * e / (1.0 + gf * e / 2.0)
    v = params.output_offset_voltage + params.amplifier_gain * bridge
    if rng is not None and params.noise_voltage_rms > 0.0:
        v = v + rng.normal(0.0, params.noise_voltage_rms, e.shape)
    return v


def voltage_per_newton(params: BracketParams) -> NDArray[np.float64]:
    """Small-signal sensitivity of the ideal chain, V/N, shape (2, 2) like ``S``."""
    gain = params.amplifier_gain * params.excitation_voltage * params.gauge_factor / 4.0
    return gain * compliance_from_params(params)


@dataclass(frozen=True)
class DriveUnit:
    """The four brackets of a drive unit (or the first ``len(brackets)`` of them).

    Parameters
    ----------
    brackets : tuple of BracketParams
        Bracket k carries gauges 2k+1, 2k+2 and cables C_{k+1}, C_{k+5}.
    drift : DriftParams
        Session-to-session and in-session drift, shared by all brackets.
    """

    brackets: tuple[BracketParams, ...]
    drift: DriftParams = DriftParams()

    def __post_init__(self) -> None:
        if not 1 <= len(self.brackets) <= 4:
            raise ValueError(f"DriveUnit needs 1..4 brackets, got {len(self.brackets)}")


def make_drive_unit(
    nominal: BracketParams | None = None,
    *,
    n_brackets: int = 4,
    variation: float = 0.05,
    drift: DriftParams | None = None,
    seed: int = 0,
) -> DriveUnit:
    """Brackets that differ like hand-assembled printed parts (seeded).

    Parameters
    ----------
    nominal : BracketParams, optional
        The design values; defaults to ``BracketParams()``.
    n_brackets : int
        Number of brackets, 1..4.
    variation : float
        Relative RMS scatter of lever arms, wall thickness, gain, output offset and of the
        nonideality magnitudes, dimensionless.
    drift : DriftParams, optional
        Defaults to ``DriftParams()``.
    seed : int
        Seed of the manufacturing scatter.
    """
    if not np.isfinite(variation) or not 0.0 <= variation < 0.3:
        raise ValueError(f"variation must be in [0, 0.3), got {variation!r}")
    p0 = BracketParams() if nominal is None else nominal
    rng = np.random.default_rng(seed)

    def vary(value: float) -> float:
        return float(value * (1.0 + variation * rng.standard_normal()))

    brackets = tuple(
        replace(
            p0,
            lever_arm_upper=vary(p0.lever_arm_upper),
            lever_arm_lower=vary(p0.lever_arm_lower),
            face_thickness=vary(p0.face_thickness),
            amplifier_gain=vary(p0.amplifier_gain),
            output_offset_voltage=vary(p0.output_offset_voltage),
            hysteresis=abs(vary(p0.hysteresis)),
            creep=abs(vary(p0.creep)),
        )
        for _ in range(n_brackets)
    )
    return DriveUnit(brackets=brackets, drift=DriftParams() if drift is None else drift)
