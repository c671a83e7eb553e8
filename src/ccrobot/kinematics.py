"""Elementary homogeneous transforms (product-of-exponentials building blocks), SI units.

Twist order is [omega; v] (paper Eq. 1); the elementary exponentials used by the model are
translations along x and z and rotations about y and z (paper, list after Eq. 1), plus the
rotation about x that the even beams need.
"""

from __future__ import annotations

import math

import numpy as np


def transform_from_translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4x4 transform of a pure translation [m]; e^{xi_tx d} = transform_from_translation(d)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def transform_from_rotation_z(angle: float) -> np.ndarray:
    """4x4 transform of a rotation about z by ``angle`` [rad] (e^{xi_rz angle})."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    return T


def transform_from_rotation_y(angle: float) -> np.ndarray:
    """4x4 transform of a rotation about y by ``angle`` [rad] (e^{xi_ry angle})."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def transform_from_beam_deflection(r: float, z: float, theta: float) -> np.ndarray:
    """Beam tip in its base frame: tx(r) tz(z) ry(theta) (paper Eq. Ts1_1), shape (4, 4)."""
    T = transform_from_rotation_y(theta)
    T[0, 3] = r
    T[2, 3] = z
    return T
