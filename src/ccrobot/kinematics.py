"""Elementary homogeneous transforms (product-of-exponentials building blocks), SI units.

Twist order is [omega; v] (paper Eq. 1); the elementary exponentials used by the model are
translations along x and z and rotations about y and z (paper, list after Eq. 1), plus the
rotation about x that the even beams need; and the compiled frame chain of the whole robot
(:func:`ring_frames_from_state`) that the static kernel evaluates every iteration.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the static kernel's floating-point flags (see ccrobot.statics._kernel)
_FAST = {"nsz"}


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


@njit(cache=True, error_model="numpy")
def beam_angle_cos_sin(beam, out):
    """cos and sin of every beam's bending-plane angle alpha (column 0 of the (N, 8) ``beam``
    table) into ``out`` (N, 2): constants of the robot, computed once per solve rather than
    in every iteration of :func:`ring_frames_from_state`."""
    for i in range(beam.shape[0]):
        out[i, 0] = math.cos(beam[i, 0])
        out[i, 1] = math.sin(beam[i, 0])


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def ring_frames_from_state(x, beam, ring_pre, cs_alpha, R_ring, p_ring, R_b, p_b, R_B, P_tip,
                           cs_theta):
    """The frame chain of the robot at beam state ``x`` (N, 3) = (r, z, theta) per beam
    (paper Eq. Ts1_1; model.md 1), compiled, as 3x3 rotations plus positions in the base
    frame: ring frames (R_ring (N + 1, 3, 3), p_ring (N + 1, 3)), beam base faces (R_b, p_b),
    bending frames R_B = R_b rz(alpha) and the beam tip load points P_tip (N, 3) [m].

    ``beam`` is the (N, 8) table of ``ModelArrays.beam`` (alpha in column 0, root length dL
    in column 4), ``ring_pre`` (N + 1, 4, 4) the constant transforms through the rings,
    ``cs_alpha`` (N, 2) cos and sin of alpha (:func:`beam_angle_cos_sin`); ``cs_theta`` (N, 2)
    receives cos and sin of every beam's theta (the outputs' rim gaps reuse them). Ring
    i + 1 = beam i's base, shifted back by dL, times tx(r) tz(z) ry(theta), shifted back by
    dL, times rz(-alpha): :func:`transform_from_beam_deflection` in 3x3 + 3 form."""
    n = x.shape[0]
    for a in range(3):
        for c in range(3):
            R_ring[0, a, c] = 1.0 if a == c else 0.0
        p_ring[0, a] = 0.0
    for i in range(n):
        # T_b = T_ring[i] @ ring_pre[i]
        for a in range(3):
            for c in range(3):
                R_b[i, a, c] = (R_ring[i, a, 0] * ring_pre[i, 0, c]
                                + R_ring[i, a, 1] * ring_pre[i, 1, c]
                                + R_ring[i, a, 2] * ring_pre[i, 2, c])
            p_b[i, a] = (p_ring[i, a] + R_ring[i, a, 0] * ring_pre[i, 0, 3]
                         + R_ring[i, a, 1] * ring_pre[i, 1, 3] + R_ring[i, a, 2] * ring_pre[i, 2, 3])
        ca = cs_alpha[i, 0]
        sa = cs_alpha[i, 1]
        dL = beam[i, 4]
        r = x[i, 0]
        z = x[i, 1]
        th = x[i, 2]
        ct = math.cos(th)
        st = math.sin(th)
        cs_theta[i, 0] = ct
        cs_theta[i, 1] = st
        for a in range(3):
            # bending frame R_B = R_b rz(alpha)
            bx = R_b[i, a, 0] * ca + R_b[i, a, 1] * sa
            by = -R_b[i, a, 0] * sa + R_b[i, a, 1] * ca
            bz = R_b[i, a, 2]
            R_B[i, a, 0] = bx
            R_B[i, a, 1] = by
            R_B[i, a, 2] = bz
            # tip point: p_b - dL bz + R_B (r, 0, z)
            P_tip[i, a] = p_b[i, a] - dL * bz + r * bx + z * bz
            # tip rotation R_B ry(theta) rz(-alpha)
            tx = bx * ct - bz * st
            tz = bx * st + bz * ct
            R_ring[i + 1, a, 0] = tx * ca - by * sa
            R_ring[i + 1, a, 1] = tx * sa + by * ca
            R_ring[i + 1, a, 2] = tz
            p_ring[i + 1, a] = P_tip[i, a] - dL * tz
