"""A side contact pushing along its surface normal at the loaded shape (shared by the
estimator's tests): the normal of the section at angle ``theta`` found by fixed point on the
shape the contact itself bends (a dead load along it)."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation.geometry import backbone_frames
from ccrobot.statics import Contact


def normal_contact(solver, m, tensions, rest, bent, s: float, theta: float, f: float):
    """(force (3,) [N], the converged solve) of a contact of magnitude ``f`` [N] at arc length
    ``s`` [m] and material angle ``theta`` [rad], normal to the tube's surface there on the
    loaded shape; ``bent`` the shape without it (the normal's first guess), ``rest`` the
    warm start and friction memory."""
    _, R = backbone_frames(m, bent, np.array([s]))
    a = theta - m.ring_frame_twist[np.searchsorted(m.ring_start, s, side="right") - 1]
    F = f * -(R[0] @ np.array([math.cos(a), math.sin(a), 0.0]))
    for _ in range(3):  # the normal at the loaded shape (a dead load along it)
        hit = solver.solve(tensions, contacts=Contact(F, s=s, theta=theta), previous=rest)
        _, R = backbone_frames(m, hit, np.array([s]))
        z = R[0][:, 2]
        F = f * (F - z * (z @ F)) / np.linalg.norm(F - z * (z @ F))
    return F, solver.solve(tensions, contacts=Contact(F, s=s, theta=theta), previous=rest)
