"""Drift of the simulated motor brackets between and within sessions (see
:mod:`ccrobot.twin.bracket`): the drift statistics of a drive unit and one session's draw."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

__all__ = ["REFERENCE_TEMPERATURE", "DriftParams", "SessionConditions", "draw_session_conditions"]

#: Reference temperature of the calibration, K (23 degC).
REFERENCE_TEMPERATURE = 296.15


def _require(name: str, value: float, low: float, high: float = np.inf) -> None:
    if not np.isfinite(value) or not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class DriftParams:
    """How much a bracket's zero and sensitivity move between and within sessions.

    Parameters
    ----------
    session_offset_strain_rms : float
        RMS of the per-session, per-gauge zero offset (adhesive relaxation, re-seating of
        the motor), strain.
    session_gain_rms : float
        RMS of the per-session relative sensitivity change, dimensionless.
    zero_drift_rate_rms : float
        RMS of the per-session, per-gauge linear zero drift rate in a session, strain/s.
    ambient_temperature_rms : float
        RMS of the session's ambient temperature around 23 degC, K.
    motor_heating : float
        Bracket temperature rise once the motor is warm, K.
    motor_heating_time_constant : float
        Time constant of that rise, s.
    """

    session_offset_strain_rms: float = 15.0e-6
    session_gain_rms: float = 2.0e-3
    zero_drift_rate_rms: float = 0.05e-6
    ambient_temperature_rms: float = 1.0
    motor_heating: float = 1.0
    motor_heating_time_constant: float = 120.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"DriftParams.{f.name} must be finite and >= 0, got {value!r}")
        if self.motor_heating_time_constant <= 0.0:
            raise ValueError(
                "DriftParams.motor_heating_time_constant must be > 0, "
                f"got {self.motor_heating_time_constant!r}"
            )

    def scaled(self, factor: float) -> DriftParams:
        """Zero offset, zero drift rate and motor heating multiplied by ``factor``."""
        if not np.isfinite(factor) or factor < 0.0:
            raise ValueError(f"factor must be finite and >= 0, got {factor!r}")
        return replace(
            self,
            session_offset_strain_rms=self.session_offset_strain_rms * factor,
            zero_drift_rate_rms=self.zero_drift_rate_rms * factor,
            motor_heating=self.motor_heating * factor,
        )


@dataclass(frozen=True)
class SessionConditions:
    """The state of one bracket in one session, drawn by :func:`draw_session_conditions`.

    Parameters
    ----------
    offset_strain : tuple of 2 float
        Zero offset of the (+y, -y) gauge, strain.
    gain : tuple of 2 float
        Relative sensitivity of the two gauges, dimensionless (1 = nominal).
    drift_rate : tuple of 2 float
        Linear zero drift of the two gauges, strain/s.
    ambient_temperature : float
        Bracket temperature at the start of the session, K.
    motor_heating : float
        Temperature rise once the motor is warm, K.
    motor_heating_time_constant : float
        Time constant of the rise, s.
    """

    offset_strain: tuple[float, float] = (0.0, 0.0)
    gain: tuple[float, float] = (1.0, 1.0)
    drift_rate: tuple[float, float] = (0.0, 0.0)
    ambient_temperature: float = REFERENCE_TEMPERATURE
    motor_heating: float = 0.0
    motor_heating_time_constant: float = 120.0

    def __post_init__(self) -> None:
        for name in ("offset_strain", "gain", "drift_rate"):
            value = getattr(self, name)
            if len(value) != 2 or not all(np.isfinite(v) for v in value):
                raise ValueError(f"SessionConditions.{name} must be 2 finite numbers, got {value}")
        if min(self.gain) <= 0.0:
            raise ValueError(f"SessionConditions.gain must be > 0, got {self.gain}")
        _require("SessionConditions.ambient_temperature", self.ambient_temperature, 200.0, 400.0)
        if self.motor_heating_time_constant <= 0.0:
            raise ValueError("SessionConditions.motor_heating_time_constant must be > 0")


def draw_session_conditions(drift: DriftParams, rng: np.random.Generator) -> SessionConditions:
    """Random conditions of one bracket in one session (normal draws with the RMS in ``drift``)."""
    return SessionConditions(
        offset_strain=tuple(rng.normal(0.0, drift.session_offset_strain_rms, 2)),
        gain=tuple(1.0 + rng.normal(0.0, drift.session_gain_rms, 2)),
        drift_rate=tuple(rng.normal(0.0, drift.zero_drift_rate_rms, 2)),
        ambient_temperature=REFERENCE_TEMPERATURE + rng.normal(0.0, drift.ambient_temperature_rms),
        motor_heating=drift.motor_heating,
        motor_heating_time_constant=drift.motor_heating_time_constant,
    )
