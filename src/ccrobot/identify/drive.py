"""The drive compliance of a rig from a contact-free calibration stroke (encoders + gauges).

The encoders measure the capstan travel; the cable's path length change along the robot is
the static model's at the measured tensions. What lies between is the cable's stretch from
the capstan to the base entry (bracket, capstan, bedding-in, free length / EA), linear in
the tension change: for every taut cable a of every frame k,

    dL_a^model(T_k) - dL_a^model(T_rest) + pulled_a,k = c (T_a,k - T_a,rest)

with pulled the travel pulled in (capstan j winds C_j in and C_j+4 out), the same relation
the contact estimator inverts (``ccrobot.estimation``). ``c`` follows by least squares (one
parameter), its standard error from the residual scatter. The robot file's
``[cables] drive_compliance_mm_per_N`` takes the result. The tip-pose fit of
:func:`ccrobot.identify.identify` cannot see this constant (it changes no shape under given
tensions), hence a fit of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ccrobot.frames import Recording
from ccrobot.robot import Robot
from ccrobot.statics import Solver

__all__ = ["DriveComplianceFit", "fit_drive_compliance"]


@dataclass(frozen=True)
class DriveComplianceFit:
    """compliance [m/N], its standard error [m/N], residual RMS [m], n residuals used."""

    compliance: float
    std: float
    residual_rms: float
    n: int


def fit_drive_compliance(
    recording: Recording,
    robot: Robot,
    *,
    frames: int = 200,
    slack_tension: float = 0.2,
    min_change: float = 0.5,
) -> DriveComplianceFit:
    """Least-squares drive compliance from a contact-free stroke: ``frames`` gauge samples
    spread over the recording after its rest window (``known_state`` of the gauges, else the
    first sample), cables above ``slack_tension`` [N] whose tension moved by at least
    ``min_change`` [N] from the rest. ValueError naming what the recording lacks."""
    for st, name in (("gauges", "tension"), ("encoder", "capstan_travel")):
        if st not in recording.streams or name not in recording[st].data:
            raise ValueError(f"recording lacks /{st}/{name}: the drive fit needs both")
    g, e = recording["gauges"], recording["encoder"]
    T = np.asarray(g["tension"], dtype=float)
    ks = g.data.get("known_state")
    rest = np.asarray(ks, bool) if ks is not None else np.zeros(T.shape[0], bool)
    if not rest.any():
        rest[0] = True
    t = g.time
    u = np.column_stack([np.interp(t, e.time, e["capstan_travel"][:, j]) for j in range(4)])
    T_rest, u_rest = T[rest].mean(axis=0), u[rest].mean(axis=0)
    after = np.flatnonzero(~rest & (t > t[rest].max()))
    if after.size < 2:
        raise ValueError("recording has no frames after its rest window: nothing to fit")
    pick = after[np.linspace(0, after.size - 1, min(frames, after.size)).astype(int)]
    solver = Solver(robot)
    res0 = solver.solve(np.maximum(T_rest, 0.0))
    L0 = np.asarray(res0.cable_length_change)
    prev = res0
    x, y = [], []
    for k in pick:
        res = solver.solve(np.maximum(T[k], 0.0), x0=prev, previous=prev)
        if not bool(res.converged):
            continue
        prev = res
        du = u[k] - u_rest
        pulled = np.concatenate([du, -du])
        r = np.asarray(res.cable_length_change) - L0 + pulled
        dT = T[k] - T_rest
        use = (T[k] > slack_tension) & (np.abs(dT) >= min_change)
        x += list(dT[use])
        y += list(r[use])
    if len(x) < 3:
        raise ValueError(
            f"{len(x)} taut cables moved by >= {min_change} N: the stroke does not load "
            "the drive enough to fit its compliance"
        )
    x, y = np.asarray(x), np.asarray(y)
    c = float(x @ y / (x @ x))
    res = y - c * x
    rms = float(np.sqrt(np.mean(res**2)))
    std = float(rms / math.sqrt(x @ x)) if x.size > 1 else math.inf
    return DriveComplianceFit(c, std, rms, int(x.size))
