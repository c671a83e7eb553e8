"""A side contact pushing along its surface normal at the loaded shape (shared by the
estimator's tests): the normal of the section at angle ``theta`` found by fixed point on the
shape the contact itself bends (a dead load along it); the rest and bending tensions those
tests press the robot at, and their frames."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation import ContactEstimator
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.frames import Frame
from ccrobot.statics import Contact, Solver, model_arrays

REST = np.full(8, 0.3)  # N, every cable at the rest state
LOAD = np.array([2.5, 3.5, 1.0, 0.3, 0.02, 0.02, 0.02, 0.3])  # N, a bend (C5-C7 slack)


def frame(t, T, w, u, known=False) -> Frame:
    """A frame at time ``t`` [s], every stream stamped then: tensions ``T`` (8,) [N], the
    wrench ``w`` (6,) [N, N m] unsaturated, capstan travel ``u`` (4,) [m]."""
    stamps = {"ft": t, "gauges": t, "encoder": t}
    return Frame(float(t), stamps, tension=np.asarray(T, float), capstan_travel=np.asarray(u),
                 wrench=np.asarray(w, float), wrench_saturated=np.zeros(6, bool),
                 known_state=known)  # fmt: skip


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


def tared_press(robot, noise, s: float, retare, theta: float = 0.8, f: float = 0.25):
    """(estimator, bent, hit, u0, u1) for a normal contact of ``f`` [N] at arc length ``s``
    [m] and angle ``theta`` [rad] on the robot bent by LOAD: a :class:`ContactEstimator` with
    ``noise``, no drive compliance and the moment re-tare ``retare``, tared on five frames
    of the rest shape at REST; the bent and the pressed solves and their capstan travels
    [m] against the rest shape."""
    solver = Solver(robot)
    m = model_arrays(robot)
    rest = solver.solve(REST)
    bent = solver.solve(LOAD, previous=rest)
    _, hit = normal_contact(solver, m, LOAD, rest, bent, s, theta, f)
    est = ContactEstimator(robot, noise=noise, tare_duration=0.004, cable_compliance=0.0)
    est.moment_retare = retare
    for k in range(5):
        est.update(frame(k * 1e-3, REST, rest.sensed_wrench, np.zeros(4), known=True))
    u0 = -(bent.cable_length_change - rest.cable_length_change)[:4]
    u1 = -(hit.cable_length_change - rest.cable_length_change)[:4]
    return est, bent, hit, u0, u1
