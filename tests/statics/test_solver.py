"""The reusable forward model (ccrobot.Solver): reuse equals ccrobot.solve, per-element
contacts in one batch equal single calls, evaluate at a converged state, options.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import CONVERGED, MAX_ITERATIONS, solver_for
from statics.cases import RESULT_ARRAYS, assert_results_equal, tensions


def test_a_reused_solver_equals_ccrobot_solve(dual):
    solver = ccrobot.Solver(dual)
    rng = np.random.default_rng(3)
    for t in rng.uniform(0.0, 3.0, (4, 8)):
        assert_results_equal(solver.solve(t), ccrobot.solve(dual, t))
    batch = rng.uniform(0.0, 3.0, (5, 8))
    assert_results_equal(solver.solve(batch, tip_force=[0.0, 0.02, 0.0]),
                         ccrobot.solve(dual, batch, tip_force=[0.0, 0.02, 0.0]))


def test_solver_options_are_those_of_solve(single):
    kw = dict(beam="bcm", tol=1e-9, max_iter=50, anderson=0, max_beam_angle=0.8,
              continuation=False, full_output=False)
    t = tensions(C1=4.0, C3=1.0)
    assert_results_equal(ccrobot.Solver(single, **kw).solve(t), ccrobot.solve(single, t, **kw))


@pytest.mark.parametrize("shape", [(40,), (5, 8)])
def test_per_element_contacts_in_one_batch_equal_single_calls(single, shape):
    """A batch of candidate contact locations (s, theta and force per element) is one call
    and gives each element exactly its own single solve (1e-12 m / N: here bit for bit)."""
    rng = np.random.default_rng(11)
    solver = ccrobot.Solver(single)
    s = rng.uniform(0.0, single.length, shape)
    theta = rng.uniform(-np.pi, np.pi, shape)
    force = rng.normal(0.0, 0.05, (*shape, 3))
    t = np.broadcast_to(tensions(C1=3.0, C2=0.5), (*shape, 8))
    batch = solver.solve(t, contacts=ccrobot.Contact(force, s=s, theta=theta))
    for idx in np.ndindex(shape):
        one = solver.solve(t[idx], contacts=ccrobot.Contact(force[idx], s=float(s[idx]),
                                                            theta=float(theta[idx])))
        for name in RESULT_ARRAYS:
            np.testing.assert_allclose(getattr(batch, name)[idx], getattr(one, name),
                                       rtol=0, atol=1e-12, err_msg=f"{name}{idx}")


def test_contact_location_arrays_broadcast_against_the_batch(single):
    solver = ccrobot.Solver(single)
    s = np.array([0.005, 0.012, 0.019])
    res = solver.solve(tensions(C1=2.0), contacts=ccrobot.Contact([0.0, 0.05, 0.0], s=s))
    assert res.tip_position.shape == (3, 3) and res.converged.all()
    one = solver.solve(tensions(C1=2.0), contacts=ccrobot.Contact([0.0, 0.05, 0.0], s=0.012))
    assert_results_equal_at(res, 1, one)
    with pytest.raises(ValueError, match=r"do not broadcast against the tensions' batch shape"):
        solver.solve(np.zeros((2, 8)), contacts=ccrobot.Contact([0.0, 0.05, 0.0], s=s))


def assert_results_equal_at(batch, idx, one):
    for name in RESULT_ARRAYS:
        np.testing.assert_array_equal(getattr(batch, name)[idx], getattr(one, name), err_msg=name)


def test_evaluate_at_a_converged_state_reproduces_the_solution(dual):
    """One map evaluation at a converged state: residual < tol, status CONVERGED, 0
    iterations, and every output the same as the solve's (bit for bit: the same kernel
    evaluates the outputs at the same state)."""
    solver = ccrobot.Solver(dual)
    t = np.array([tensions(C1=3.0, C6=1.0), tensions(C2=2.0)])
    contact = ccrobot.Contact([0.0, 0.0, -0.05], s=np.array([0.02, 0.03]))
    res = solver.solve(t, contacts=contact)
    ev = solver.evaluate(res.state, t, contacts=contact)
    assert np.all(ev.residual < solver.tol) and np.all(ev.residual == res.residual)
    np.testing.assert_array_equal(ev.status, CONVERGED)
    np.testing.assert_array_equal(ev.iterations, 0)
    for name in set(RESULT_ARRAYS) - {"iterations"}:
        np.testing.assert_array_equal(getattr(ev, name), getattr(res, name), err_msg=name)
    straight = solver.evaluate(np.broadcast_to(solver.model.straight_state, (2, dual.n_beams, 3)), t)
    np.testing.assert_array_equal(straight.status, MAX_ITERATIONS)  # not a solution
    assert np.all(straight.residual > 1e-3)


def test_evaluate_needs_a_state(single):
    with pytest.raises(ValueError, match="state = None"):
        ccrobot.Solver(single).evaluate(None, tensions(C1=1.0))


def test_solve_takes_its_solver_from_a_cache_keyed_on_the_robot_value(single):
    """No id() keys: an equal robot (a copy) shares the Solver, a changed one does not."""
    twin = dataclasses.replace(single)
    assert twin is not single and twin == single
    assert solver_for(twin) is solver_for(single)
    other = dataclasses.replace(single, tip_cap_length=single.tip_cap_length * 2)
    assert solver_for(other) is not solver_for(single)
    assert_results_equal(ccrobot.solve(twin, tensions(C1=2.0)),
                         ccrobot.solve(single, tensions(C1=2.0)))


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(beam="timoshenko"), r"beam = 'timoshenko'"),
    (dict(tol=-1.0), r"tol = -1\.0"),
    (dict(max_iter=0), r"max_iter = 0"),
    (dict(anderson=21), r"anderson = 21"),
    (dict(max_beam_angle=4.0), r"max_beam_angle = 4\.0"),
])
def test_bad_solver_options_raise_value_error_naming_the_option(single, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ccrobot.Solver(single, **kwargs)


def test_solver_rejects_a_non_robot():
    with pytest.raises(ValueError, match="must be a ccrobot.Robot"):
        ccrobot.Solver("dual")
