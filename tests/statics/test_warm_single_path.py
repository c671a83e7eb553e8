"""A warm-started single solve (``x0`` given) takes the Solver's cheap single-case input path;
it must give exactly what the general path gives, and leave bad ``x0`` to the general path's
checks."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot


@pytest.fixture(scope="module")
def dual():
    return ccrobot.load_robot("dual")


@pytest.mark.parametrize("with_contact", [False, True], ids=["no_contact", "contact"])
def test_warm_single_solve_equals_the_general_path(dual, with_contact):
    solver = ccrobot.Solver(dual)
    t = np.zeros(8)
    t[0], t[1] = 2.5, 0.8
    contact = ccrobot.Contact([0.0, 0.05, 0.01], s=0.6 * dual.length, theta=0.4) if (
        with_contact) else None
    prev = solver.solve(t * 0.97, contacts=contact)
    fast = solver.solve(t, contacts=contact, x0=prev)  # a result: the cheap path
    general = solver.solve(t, contacts=contact, x0=prev.state.tolist())  # a list: general
    assert fast.converged and fast.iterations < solver.solve(t, contacts=contact).iterations
    for name in ("state", "tip_pose", "base_wrench", "cable_lengths", "residual", "iterations"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(general, name))


def test_bad_warm_start_is_still_rejected(dual):
    solver = ccrobot.Solver(dual)
    x = solver.solve({"C1": 1.0}).state.copy()
    x[3, 2] = np.nan
    with pytest.raises(ValueError, match="x0"):
        solver.solve({"C1": 1.0}, x0=x)
    with pytest.raises(ValueError, match="x0"):
        solver.solve({"C1": 1.0}, x0=np.zeros((5, 3)))
