"""fit_drive_compliance: the compliance back from a stroke made with a known one."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.frames import Recording, Stream
from ccrobot.identify import fit_drive_compliance


def _stroke(robot, c, n=12, noise=0.0, seed=0):
    """Gauges and encoders of a contact-free stroke whose travel is the model's path change
    plus the drive stretch c x dT (C1-C4 pulled, C5-C8 slack: their capstans follow C1-C4)."""
    solver = ccrobot.Solver(robot)
    rest_T = np.array([0.3, 0.3, 0.3, 0.3, 0.05, 0.05, 0.05, 0.05])
    load = np.array([2.5, 3.5, 1.0, 0.8, 0.05, 0.05, 0.05, 0.05])
    res0 = solver.solve(rest_T)
    L0 = np.asarray(res0.cable_length_change)
    Ts, us = [rest_T, rest_T], [np.zeros(4), np.zeros(4)]
    prev = res0
    for f in np.linspace(0.1, 1.0, n):
        T = rest_T + f * (load - rest_T)
        res = solver.solve(T, x0=prev, previous=prev)
        assert res.converged
        prev = res
        dL = np.asarray(res.cable_length_change) - L0
        us.append((c * (T - rest_T) - dL)[:4])  # pulled in = stretch - path change
        Ts.append(T)
    T = np.array(Ts)
    u = np.array(us) + noise * np.random.default_rng(seed).normal(size=(len(us), 4))
    t = np.arange(T.shape[0]) * 0.01
    known = np.zeros(T.shape[0], bool)
    known[:2] = True
    return Recording(
        "runtime_log",
        {
            "gauges": Stream(t, {"tension": T, "known_state": known}),
            "encoder": Stream(t, {"capstan_travel": u}),
        },
    )


def test_recovers_a_known_compliance(dual):
    """Exact data: 0.3 mm/N back to 1e-12 m/N; 1 um encoder noise: within 3 standard errors."""
    fit = fit_drive_compliance(_stroke(dual, 0.3e-3), dual)
    assert fit.compliance == pytest.approx(0.3e-3, abs=1e-12)  # m/N
    assert fit.n > 10 and fit.residual_rms < 1e-12
    noisy = fit_drive_compliance(_stroke(dual, 0.3e-3, noise=1e-6), dual)
    assert abs(noisy.compliance - 0.3e-3) < 3 * noisy.std + 1e-12 and noisy.std < 2e-5


def test_names_what_the_recording_lacks(dual):
    rec = Recording("runtime_log", {"gauges": Stream([0.0], {"tension": np.zeros((1, 8))})})
    with pytest.raises(ValueError, match="encoder/capstan_travel"):
        fit_drive_compliance(rec, dual)
