"""The contact / no-contact call's second test: the moments (docs/perception.md, "No contact").

The first test is the step-1 force's chi^2 against its covariance (3 components). A light
contact far along the robot moves the moments by its lever arm long before its force rises
above the F/T's noise: with the moments re-tared (:mod:`ccrobot.estimation.retare`), a
contact of 10 mN at 30 mm moves them by 0.3 mN m against a noise of about 0.1. The matched
test: for each point r(s) of a grid along the robot (the last no-contact shape), the
generalised least-squares fit of the contact wrench model w = A(s) F, A = [I; [r]x], to the
step-1 wrench (all six components, their covariance) improves the chi^2 of w = 0 by

    Delta chi^2(s) = b' N^-1 b,   N = A' P A,   b = A' P w_c,   P = cov^-1,

a chi^2 with 3 degrees of freedom at each s when there is no contact. The frame is a
contact when the largest over the grid exceeds ``moment_chi2`` (22.9: the 99.9 % point of
chi^2_3, 16.3, for the 24 looks of the grid, Bonferroni: chi^2_3 at 1 - 0.001 / 24).
"""

from __future__ import annotations

import numpy as np

from ccrobot.estimation._kernels import frames_along
from ccrobot.statics import ModelArrays, StaticsResult

__all__ = ["MOMENT_CHI2", "moment_test_chi2", "points_of_shape"]

#: chi^2_3 at 1 - 0.001 / 24: the 99.9 % point over a grid of 24 independent looks.
MOMENT_CHI2 = 22.9


def points_of_shape(model: ModelArrays, result: StaticsResult, s: np.ndarray) -> np.ndarray:
    """Backbone points (B, 3) [m, base frame] of ONE solved shape ``result`` at the arc
    lengths ``s`` (B,) [m] (:func:`ccrobot.estimation.geometry.backbone_frames` takes a
    batch of B shapes, one per arc length)."""
    s = np.ascontiguousarray(np.asarray(s, dtype=float).reshape(-1))
    B, n = s.size, model.n_beams
    one = (1, n, 4, 4)
    tips = np.ascontiguousarray(
        np.broadcast_to(np.asarray(result.T_base_beam_tip).reshape(one), (B, n, 4, 4))
    )
    bases = np.ascontiguousarray(
        np.broadcast_to(np.asarray(result.T_base_beam_base).reshape(one), (B, n, 4, 4))
    )
    point, rot = np.empty((B, 3)), np.empty((B, 3, 3))
    frames_along(
        model.ring_start, model.ring_length, n, float(model.length), s, tips, bases, point, rot
    )
    return point


def moment_test_chi2(points: np.ndarray, wrench: np.ndarray, cov: np.ndarray) -> float:
    """The largest Delta chi^2 over ``points`` (B, 3) [m] of a contact there, its force
    free, against none, for the step-1 contact wrench ``wrench`` (6,) [N, N m, base frame,
    about the base origin] of covariance ``cov`` (6, 6) (see the module notes)."""
    P = np.linalg.inv(cov)
    r = np.asarray(points, dtype=float)
    B = r.shape[0]
    A = np.zeros((B, 6, 3))
    A[:, :3, :] = np.eye(3)
    A[:, 3, 1], A[:, 3, 2] = -r[:, 2], r[:, 1]  # [r]x F = r x F
    A[:, 4, 0], A[:, 4, 2] = r[:, 2], -r[:, 0]
    A[:, 5, 0], A[:, 5, 1] = -r[:, 1], r[:, 0]
    AtP = np.einsum("bki,kl->bil", A, P)
    N = np.einsum("bil,blj->bij", AtP, A)
    b = AtP @ np.asarray(wrench, dtype=float)
    return float(np.max(np.einsum("bi,bi->b", b, np.linalg.solve(N, b[..., None])[..., 0])))
