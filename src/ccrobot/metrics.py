"""Pose error metrics shared by every model comparison (Table 2, ``ccrobot compare``).

>>> import numpy as np
>>> T = np.eye(4); T[:3, 3] = (0.0, 0.0, 0.03)
>>> U = T.copy(); U[0, 3] += 1e-3
>>> angle, distance = tip_errors(T, U)
>>> float(angle), round(float(distance), 9)
(0.0, 0.001)
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["tip_errors"]


def tip_errors(T_base_tip_a: Any, T_base_tip_b: Any) -> tuple[np.ndarray, np.ndarray]:
    """Angle between the tip axes and distance between the tip positions of two poses.

    Parameters
    ----------
    T_base_tip_a, T_base_tip_b : array_like, shape (..., 4, 4)
        Tip poses in the base frame [m] (homogeneous transforms; broadcast against each
        other).

    Returns
    -------
    angle : ndarray, shape (...)
        Angle between the two tip z axes [rad], in [0, pi] (the cosine is clipped to [-1, 1]
        before ``arccos``, so rounding never gives NaN).
    distance : ndarray, shape (...)
        Euclidean distance between the tip positions [m].

    Notes
    -----
    The paper's Table 2 scores the tip axis, not the full rotation: a twist about the tip axis
    is not an error here.
    """
    a = np.asarray(T_base_tip_a, dtype=float)
    b = np.asarray(T_base_tip_b, dtype=float)
    if a.shape[-2:] != (4, 4) or b.shape[-2:] != (4, 4):
        raise ValueError(
            f"tip_errors: poses must have shape (..., 4, 4), got {a.shape} and {b.shape}"
        )
    c = np.clip(np.sum(a[..., :3, 2] * b[..., :3, 2], axis=-1), -1.0, 1.0)
    return np.arccos(c), np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)
