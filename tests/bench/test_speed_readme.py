"""The machine-independent numbers of docs/speed.md (solver speed): converged fractions and mean
iterations of the seeded load cases that `ccrobot bench speed` times (the rates themselves are
measurements, labelled with the machine and load, and not pinned). At the precision stated
(0.1 iteration -> +-0.05, 0.1 % -> +-0.05 %).
"""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.bench.speed import warm_contact_solve, workspace_tensions


@pytest.mark.parametrize(("name", "iterations"), [("dual-linear", 4.1), ("dual", 5.7)])
def test_batch_table_iterations_and_convergence(name, iterations):
    """First table: the batch of 10,000 working-range cases (seed 1), cold from straight."""
    res = ccrobot.solve(ccrobot.load_robot(name), workspace_tensions(10000, 1), parallel=True)
    assert float(res.converged.mean()) == 1.0  # 100.0 %
    assert float(res.iterations.mean()) == pytest.approx(iterations, abs=0.05)


# (label, options, working range: converged %, mean iterations; large deflection: the same)
ACCELERATION = [
    ("plain iteration", dict(anderson=0, continuation=False), (100.0, 7.2), (100.0, 13.4)),
    ("Anderson m=3", dict(anderson=3, continuation=False), (100.0, 5.7), (100.0, 8.9)),
    ("Anderson m=3 + continuation (default)", dict(), (100.0, 5.7), (100.0, 8.9)),
]


@pytest.mark.parametrize(
    ("label", "kw", "working", "large"), ACCELERATION, ids=[a[0] for a in ACCELERATION]
)
def test_acceleration_table(label, kw, working, large):
    """Third table (`acceleration_table`: dual, 2,000 cases, seed 2; working range up to
    6 / 3 N, large deflection up to 9.5 / 5 N per segment pair)."""
    robot = ccrobot.load_robot("dual")
    for limits, (pct, it) in (((6.0, 3.0), working), ((9.5, 5.0), large)):
        res = ccrobot.solve(robot, workspace_tensions(2000, 2, limits=limits), parallel=True, **kw)
        ok = res.converged
        assert 100 * float(ok.mean()) == pytest.approx(pct, abs=0.05), limits
        assert float(res.iterations[ok].mean()) == pytest.approx(it, abs=0.05), limits


def test_default_tolerance_saves_iterations():
    """docs/speed.md: tol 1e-8 instead of 1e-10 saves 1.1 iterations in the working range on dual,
    0.9 on dual-linear (measured on the 10,000 cases of
    the batch table, seed 1)."""
    cases = workspace_tensions(10000, 1)
    for name, saved_ref in (("dual", 1.1), ("dual-linear", 0.9)):
        robot = ccrobot.load_robot(name)
        loose = ccrobot.solve(robot, cases, parallel=True)
        tight = ccrobot.solve(robot, cases, parallel=True, tol=1e-10)
        assert np.all(loose.converged) and np.all(tight.converged)
        saved = float(tight.iterations.mean() - loose.iterations.mean())
        assert saved == pytest.approx(saved_ref, abs=0.05), name


def test_warm_contact_solve_iterations():
    """docs/speed.md: a warm-started contact solve along a tracking sequence, 4.1 iterations."""
    solver = ccrobot.Solver(ccrobot.load_robot("dual"))
    t = np.zeros(8)
    t[0], t[1] = 2.5, 0.8  # the tensions of measure_solver
    _, iterations = warm_contact_solve(solver, t, 2000)
    assert iterations == pytest.approx(4.1, abs=0.05)
