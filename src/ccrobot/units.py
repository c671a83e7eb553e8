"""Designer units at the edges, SI inside: every conversion factor and ``G`` in one place.

Files, CSV columns, CLI flags and plot labels carry unit suffixes (``tip_x_mm``,
``moment_Nmm``, ``load_g``, ``plane_deg``); every array inside ccrobot is SI (m, N, N m, rad,
kg, s). Convert with these functions at the edge, nowhere else.

>>> mm_from_m(0.0032)
3.2
>>> round(force_from_grams(25.0), 6)    # a 25 g weight [N]
0.24525
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "DEG",
    "G",
    "MM",
    "deg_from_rad",
    "force_from_grams",
    "m_from_mm",
    "mm_from_m",
    "nmm_from_nm",
    "nm_from_nmm",
    "rad_from_deg",
]

#: Standard gravity used throughout (the paper's weights and the body weight) [m/s^2].
G = 9.81
#: One millimetre [m].
MM = 1e-3
#: One degree [rad].
DEG = math.pi / 180.0


def mm_from_m(x: Any) -> Any:
    """Length [m] -> [mm] (any shape; floats stay floats)."""
    return x * 1e3 if isinstance(x, float | int) else np.asarray(x, dtype=float) * 1e3


def m_from_mm(x: Any) -> Any:
    """Length [mm] -> [m]."""
    return x * 1e-3 if isinstance(x, float | int) else np.asarray(x, dtype=float) * 1e-3


def nmm_from_nm(x: Any) -> Any:
    """Moment [N m] -> [N mm]."""
    return mm_from_m(x)


def nm_from_nmm(x: Any) -> Any:
    """Moment [N mm] -> [N m]."""
    return m_from_mm(x)


def deg_from_rad(x: Any) -> Any:
    """Angle [rad] -> [deg] (``numpy.degrees``)."""
    return float(np.degrees(x)) if isinstance(x, float | int) else np.degrees(x)


def rad_from_deg(x: Any) -> Any:
    """Angle [deg] -> [rad] (``numpy.radians``)."""
    return float(np.radians(x)) if isinstance(x, float | int) else np.radians(x)


def force_from_grams(mass_g: Any) -> Any:
    """Weight [N] of a mass given in grams, under :data:`G`."""
    return mass_g * 1e-3 * G
