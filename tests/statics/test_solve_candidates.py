"""``Solver.solve_candidates`` (one contact at B candidate arc lengths, packed straight into the
kernel's buffers: the contact estimator's lean path) must give exactly what ``Solver.solve``
gives with a ``Contact`` per candidate, cold, warm-started and with friction memory, on a ring,
on a beam and at the tip; wrong shapes and bad values are refused."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot

FIELDS = (
    "state",
    "tip_pose",
    "base_wrench",
    "sensed_wrench",
    "cable_length_change",
    "span_tensions",
    "T_base_beam_tip",
    "T_base_beam_base",
    "status",
    "iterations",
)


@pytest.fixture(scope="module")
def setup():
    robot = ccrobot.load_robot("dual")
    solver = ccrobot.Solver(robot, max_iter=60)
    t = np.zeros(8)
    t[0], t[1], t[4] = 2.5, 0.8, 0.3
    L = solver.model.length
    # spread over both segments, onto rings and beams, and the tip itself
    s = np.array([0.05, 0.31, 0.5, 0.62, 0.83, 0.97, 1.0]) * L
    return solver, t, s


@pytest.mark.parametrize("warm", ["cold", "x0", "x0+previous"])
@pytest.mark.parametrize("theta", [0.0, 1.1])
def test_equals_solve(setup, warm, theta):
    solver, t, s = setup
    force = np.array([0.04, -0.12, 0.03])
    kw = {}
    if warm != "cold":
        prev = solver.solve(t * 0.95, contacts=ccrobot.Contact(force * 0.9, s=s[-1]))
        kw["x0"] = np.asarray(prev.state)
        if warm == "x0+previous":
            kw["previous"] = np.asarray(prev.span_tensions)
    ref = solver.solve(t, contacts=ccrobot.Contact(force, s=s, theta=theta), parallel=False, **kw)
    got = solver.solve_candidates(t, force, s, theta=theta, **kw)
    assert got.status.shape == (s.size,) and bool(np.all(got.converged))
    for name in FIELDS:  # bit for bit: the same input buffer goes to the same kernel
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    one = solver.solve_candidates(t, force, s[2:3], theta=theta, **kw)  # B = 1
    np.testing.assert_array_equal(one.state[0], ref.state[2])


def test_bad_inputs_are_refused(setup):
    solver, t, s = setup
    f = np.array([0.0, 0.1, 0.0])
    with pytest.raises(ValueError, match="tensions"):
        solver.solve_candidates(t[:7], f, s)
    with pytest.raises(ValueError, match="tensions"):
        solver.solve_candidates(-t, f, s)
    with pytest.raises(ValueError, match="force"):
        solver.solve_candidates(t, np.array([np.nan, 0, 0]), s)
    with pytest.raises(ValueError, match=r"\(B,\)"):
        solver.solve_candidates(t, f, s.reshape(1, -1))
    with pytest.raises(ValueError, match="x0"):
        solver.solve_candidates(t, f, s, x0=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="previous"):
        solver.solve_candidates(t, f, s, previous=np.zeros((8, 2)))
